// SHA-256 (FIPS 180-4) of a byte string, as lowercase hex. Written here (about 60 lines) so the
// manifest checksums need no OpenSSL dependency.
#pragma once
#include <string>

namespace dage {
std::string Sha256Hex(const std::string& data);
}
