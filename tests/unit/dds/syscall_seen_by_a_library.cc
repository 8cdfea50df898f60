// A shared library's reference to syscall(), versioned as libfastrtps.so's is (syscall@GLIBC_...): what the dynamic
// linker binds it to (tests/unit/dds/test_thread_id.cc).
#include <unistd.h>

extern "C" void* SyscallAsASharedLibrarySeesIt() { return reinterpret_cast<void*>(&syscall); }
