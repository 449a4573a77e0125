#pragma once
// A deliberately dumb HTTP client on raw loopback sockets, for sending what well-behaved
// clients never send (endless lines, chunked bombs, forged headers) and seeing exactly what
// the server answers. Every call is bounded by a timeout.
#include <chrono>
#include <optional>
#include <string>

namespace semmap::test {

class RawConnection {
 public:
  /// Connects to 127.0.0.1:port; check ok().
  explicit RawConnection(int port);
  ~RawConnection();
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;

  bool ok() const { return fd_ >= 0; }
  /// Sends everything; false when the server closed or reset the connection meanwhile.
  bool send(const std::string& bytes);
  /// Reads until the peer closes, `until` appears in what was read, or the timeout passes.
  std::string receive(std::chrono::milliseconds timeout, const std::string& until = "");
  /// True when the server has closed its side (read returns EOF or reset) within the timeout.
  bool closedByPeer(std::chrono::milliseconds timeout);

 private:
  int fd_ = -1;
};

/// The status code of the first response in `raw` ("HTTP/1.1 431 ..."), or 0.
int statusOf(const std::string& raw);

/// One GET on a fresh connection with Connection: close; returns the status (0 on failure).
int simpleGet(int port, const std::string& target);

}  // namespace semmap::test
