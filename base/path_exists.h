// Existence checks for paths that come from a file's contents (image names in a pose list, a
// transforms.json, a COLMAP images.txt): such a name may be too long or otherwise unusable, and
// std::filesystem::exists(path) throws for those instead of answering. Here they count as absent,
// so the caller's own "missing" error names the file and the fix.
#pragma once
#include <string>

namespace dage {

bool PathExists(const std::string& path);

}  // namespace dage
