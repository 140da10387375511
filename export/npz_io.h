// NumPy .npz archives (np.savez and np.savez_compressed): a ZIP of .npy members, read in memory
// with libzip.
#pragma once
#include <map>
#include <string>

#include "export/npy_io.h"

namespace dage {

// Member name (without ".npy") -> array. Throws dage::Error naming the file (and member).
std::map<std::string, NpyArray> ReadNpz(const std::string& path);

}  // namespace dage
