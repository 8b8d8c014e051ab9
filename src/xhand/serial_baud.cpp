// termios2 / BOTHER: any baud rate, e.g. the XHAND's 3,000,000. Kept in a
// translation unit of its own because <asm/termbits.h> and glibc's
// <termios.h> define the same names and cannot be included together.
#include <asm/termbits.h>
#include <sys/ioctl.h>

#include <cerrno>

namespace modex::xhand::detail {

// 0 on success, else the errno of the failing ioctl.
int setBaudTermios2(int fd, int baud) {
  struct termios2 tio;
  if (ioctl(fd, TCGETS2, &tio) != 0) return errno;
  tio.c_cflag &= ~CBAUD;
  tio.c_cflag |= BOTHER;
  tio.c_ispeed = static_cast<speed_t>(baud);
  tio.c_ospeed = static_cast<speed_t>(baud);
  tio.c_cflag &= ~(CBAUD << IBSHIFT);
  tio.c_cflag |= BOTHER << IBSHIFT;
  if (ioctl(fd, TCSETS2, &tio) != 0) return errno;
  return 0;
}

}  // namespace modex::xhand::detail
