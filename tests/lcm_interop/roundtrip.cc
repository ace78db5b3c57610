// The C++ side of the golden interop tests (tests/bus_golden.rs): lcm-gen 1.3.1's C++ classes, built
// with g++ against liblcm's headers. For every type it prints lcm-gen's fingerprint and, for every
// message file IN/<type>.bin, decodes it, encodes it again and writes OUT/<type>.bin.
//
// The test writes headers.inc (#include lines) and types.inc (LCM_TYPE(cpp_class, "lcm.name") lines).
#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "headers.inc"

template <typename T>
static int roundtrip(const char *name, const std::string &in_dir, const std::string &out_dir) {
    std::printf("hash %s %016" PRIx64 "\n", name, (uint64_t)T::getHash());
    std::ifstream in(in_dir + "/" + name + ".bin", std::ios::binary);
    if (!in) return 0;
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    T msg;
    int used = msg.decode(bytes.data(), 0, (int)bytes.size());
    if (used != (int)bytes.size()) {
        std::printf("error %s decode returned %d for %zu bytes\n", name, used, bytes.size());
        return 1;
    }
    std::vector<char> out(msg.getEncodedSize());
    int written = msg.encode(out.data(), 0, (int)out.size());
    if (written != (int)out.size()) {
        std::printf("error %s encode returned %d for %zu bytes\n", name, written, out.size());
        return 1;
    }
    std::ofstream(out_dir + "/" + name + ".bin", std::ios::binary).write(out.data(), out.size());
    std::printf("ok %s %zu\n", name, out.size());
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s IN_DIR OUT_DIR\n", argv[0]);
        return 2;
    }
    int failures = 0;
#define LCM_TYPE(cls, name) failures += roundtrip<cls>(name, argv[1], argv[2]);
#include "types.inc"
#undef LCM_TYPE
    return failures == 0 ? 0 : 1;
}
