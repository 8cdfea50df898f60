// Fast DDS's thread-id system calls answered per thread (services/dds/thread_id.cc): every thread gets its own
// id, a fork's child its own, every other system call does what the C library's does, and Fast DDS's library,
// which asks for the C library's version of it, is given this one.
#include <dlfcn.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <string>
#include <thread>

extern "C" void* SyscallAsASharedLibrarySeesIt();  // syscall_seen_by_a_library.cc

namespace caging {
namespace {

TEST(ThreadId, IsTheKernelsOwnForEveryThread) {
  const long main_thread = syscall(SYS_gettid);
  EXPECT_EQ(main_thread, gettid());
  EXPECT_EQ(syscall(SYS_gettid), main_thread);
  long other_thread = 0;
  long other_thread_from_kernel = 0;
  std::thread([&] {
    other_thread = syscall(SYS_gettid);
    other_thread_from_kernel = gettid();
  }).join();
  EXPECT_EQ(other_thread, other_thread_from_kernel);
  EXPECT_NE(other_thread, main_thread);
}

TEST(ThreadId, AForksChildHasItsOwn) {
  ASSERT_EQ(syscall(SYS_gettid), gettid());  // the parent's is kept
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) _exit(syscall(SYS_gettid) == getpid() ? 0 : 1);  // a fork's one thread: its id is the pid
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child was told its parent's thread id";
}

TEST(ThreadId, EveryOtherSystemCallIsTheCLibrarysWithAllSixArguments) {
  EXPECT_EQ(syscall(SYS_getpid), getpid());
  errno = 0;
  EXPECT_EQ(syscall(SYS_close, -1), -1);
  EXPECT_EQ(errno, EBADF);
  // mmap takes six: the sixth, the offset, picks the file's second page.
  char path[] = "/tmp/caging_thread_id_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  unlink(path);
  const long page = sysconf(_SC_PAGESIZE);
  const std::string content = std::string(page, 'a') + std::string(page, 'b');
  ASSERT_EQ(write(fd, content.data(), content.size()), static_cast<ssize_t>(content.size()));
  const long mapped = syscall(SYS_mmap, nullptr, page, PROT_READ, MAP_PRIVATE, fd, page);
  ASSERT_NE(mapped, -1) << errno;
  const char* second_page = reinterpret_cast<const char*>(mapped);
  EXPECT_EQ(second_page[0], 'b');
  EXPECT_EQ(second_page[page - 1], 'b');
  EXPECT_EQ(syscall(SYS_munmap, mapped, page), 0);
  close(fd);
}

TEST(ThreadId, IsTheOneASharedLibrarysReferenceBindsTo) {
  void* ours = reinterpret_cast<void*>(&syscall);
  void* the_c_librarys = dlsym(RTLD_NEXT, "syscall");
  ASSERT_NE(the_c_librarys, nullptr);
  EXPECT_NE(ours, the_c_librarys);
  EXPECT_EQ(SyscallAsASharedLibrarySeesIt(), ours);
}

}  // namespace
}  // namespace caging
