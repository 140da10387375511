// Crash-safe file output: data goes to "<stem>.tmp-<pid>-<n><ext>" beside <path> (n counts the
// process's writes, so threads writing one path at once do not share a temporary), is fsync'ed,
// then renamed over <path>, so a killed run never leaves a file that looks finished.
#pragma once
#include <functional>
#include <string>

namespace dage {

// Calls write(tmp_path) and commits tmp_path to path on success; removes tmp_path on failure.
void WriteAtomically(const std::string& path, const std::function<void(const std::string& tmp_path)>& write);
// Writes a whole string atomically.
void WriteFileAtomically(const std::string& path, const std::string& contents);
std::string ReadFile(const std::string& path);
// fsync on a directory so a rename inside it is durable.
void SyncDirectory(const std::string& dir);

}  // namespace dage
