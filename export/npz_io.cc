#include "export/npz_io.h"

#include <zip.h>

#include <memory>

#include "base/atomic_file.h"
#include "base/error.h"

namespace dage {

std::map<std::string, NpyArray> ReadNpz(const std::string& path) {
  const std::string bytes = ReadFile(path);
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &err);
  if (!src) Fail(path, std::string("cannot be read as a ZIP archive (") + zip_error_strerror(&err) + ")", "give an .npz written by numpy");
  zip_t* raw = zip_open_from_source(src, ZIP_RDONLY | ZIP_CHECKCONS, &err);
  if (!raw) {
    zip_source_free(src);
    const std::string why = zip_error_strerror(&err);
    zip_error_fini(&err);
    Fail(path, "is not an npz archive (" + why + ")", "give an .npz written by numpy");
  }
  std::unique_ptr<zip_t, void (*)(zip_t*)> archive(raw, [](zip_t* z) { zip_discard(z); });
  std::map<std::string, NpyArray> out;
  const zip_int64_t n = zip_get_num_entries(archive.get(), 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    if (zip_stat_index(archive.get(), zip_uint64_t(i), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE) || !(st.valid & ZIP_STAT_NAME))
      Fail(path, "has an unreadable member " + std::to_string(i), "re-save the file");
    std::string name = st.name;
    if (st.size > (zip_uint64_t(1) << 34)) Fail(path + ":" + name, "member is too large", "re-save the file");
    std::unique_ptr<zip_file_t, int (*)(zip_file_t*)> f(zip_fopen_index(archive.get(), zip_uint64_t(i), 0), &zip_fclose);
    if (!f) Fail(path + ":" + name, "cannot be opened (" + std::string(zip_strerror(archive.get())) + ")", "re-save the file");
    std::string data(size_t(st.size), '\0');
    const zip_int64_t got = zip_fread(f.get(), data.data(), st.size);
    if (got < 0 || zip_uint64_t(got) != st.size) Fail(path + ":" + name, "is truncated or corrupt", "re-save the file");
    if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
    out[name] = ParseNpy(data, path + ":" + st.name);
  }
  if (out.empty()) Fail(path, "holds no arrays", "give an .npz written by numpy");
  return out;
}

}  // namespace dage
