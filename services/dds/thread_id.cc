// Debian's Fast DDS 2.9.1 is built with its assertions on, and one of them checks which thread holds a reliable
// reader's per-writer lock: `syscall(SYS_gettid)`, some eight times for every sample a reliable reader takes in.
// On this project's virtual machines a system call costs about 1 us, and those were 77 of the 127 system calls of
// a 3-robot lockstep tick (docs/benchmarks.md). A thread's id does not change while the thread lives, so every
// program of this project answers that one call from a copy kept per thread.
//
// How: this definition of `syscall` is in the executable, which the dynamic linker searches before the C library,
// so Fast DDS's calls bind to it (`tests/unit/dds/test_thread_id.cc` checks that). Every other system call goes on to
// the C library's `syscall`, and so does the first gettid of each thread (through `gettid()`, which does not come
// here).
#include <dlfcn.h>
#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cstdarg>
#include <cstdio>
#include <cstdlib>

namespace {

thread_local pid_t own_thread_id = 0;  // 0: not asked yet

using SyscallFunction = long (*)(long, ...);

SyscallFunction CLibrarySyscall() {
  static const auto function = reinterpret_cast<SyscallFunction>(dlsym(RTLD_NEXT, "syscall"));
  if (!function) {
    std::fputs("the C library's syscall() was not found\n", stderr);
    std::abort();
  }
  return function;
}

// At load, before any thread of the program runs: the C library's function looked up, and a fork's child (its one
// thread has an id of its own) told to ask again.
[[maybe_unused]] const bool kInitialised = [] {
  CLibrarySyscall();
  pthread_atfork(nullptr, nullptr, [] { own_thread_id = 0; });
  return true;
}();

}  // namespace

extern "C" long syscall(long number, ...) noexcept {
  if (number == SYS_gettid) {
    if (own_thread_id == 0) own_thread_id = gettid();
    return own_thread_id;
  }
  // A system call takes at most six arguments. As the C library's own syscall does, all six are passed on however
  // many the caller gave: the kernel reads only those the call has.
  va_list arguments;
  va_start(arguments, number);
  long a[6];
  for (long& argument : a) argument = va_arg(arguments, long);
  va_end(arguments);
  return CLibrarySyscall()(number, a[0], a[1], a[2], a[3], a[4], a[5]);
}
