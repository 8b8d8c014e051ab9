// For tests: an OpenAI-compatible chat-completion server on 127.0.0.1 with
// canned replies, served in order (the last one repeats). Records each
// request so that tests can look at what the client sent.
#pragma once
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

namespace modex::testing {

struct CannedReply {
  int status = 200;
  std::string body;   // the whole HTTP body
  int delay_ms = 0;   // before answering (timeouts)
  // a chat completion whose assistant message is `content`
  static CannedReply chat(const std::string& content) {
    nlohmann::json j = {{"id", "x"}, {"object", "chat.completion"},
                        {"choices", {{{"index", 0}, {"message", {{"role", "assistant"}, {"content", content}}},
                                      {"finish_reason", "stop"}}}}};
    return {200, j.dump(), 0};
  }
};

class FakeLlmServer {
 public:
  FakeLlmServer() {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = 0;  // any free port
    ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
    ::listen(fd_, 8);
    socklen_t len = sizeof addr;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] { serve(); });
  }
  ~FakeLlmServer() {
    stop_ = true;
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    thread_.join();
  }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  void setReplies(std::vector<CannedReply> replies) {
    std::lock_guard<std::mutex> lock(mutex_);
    replies_ = std::move(replies);
    next_ = 0;
  }
  struct Request {
    std::string head, body;
  };
  std::vector<Request> requests() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return requests_;
  }

 private:
  void serve() {
    while (!stop_) {
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) continue;
      std::string in;
      char buf[4096];
      std::size_t head_end = std::string::npos, need = 0;
      while (true) {
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) break;
        in.append(buf, n);
        if (head_end == std::string::npos && (head_end = in.find("\r\n\r\n")) != std::string::npos) {
          const auto p = in.find("Content-Length:");
          need = p == std::string::npos ? 0 : std::stoul(in.substr(p + 15));
        }
        if (head_end != std::string::npos && in.size() >= head_end + 4 + need) break;
      }
      CannedReply r;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (head_end != std::string::npos) requests_.push_back({in.substr(0, head_end), in.substr(head_end + 4)});
        if (!replies_.empty()) r = replies_[std::min(next_++, replies_.size() - 1)];
      }
      if (r.delay_ms) std::this_thread::sleep_for(std::chrono::milliseconds(r.delay_ms));
      const std::string out = "HTTP/1.1 " + std::to_string(r.status) + " X\r\nContent-Type: application/json\r\n" +
                              "Content-Length: " + std::to_string(r.body.size()) + "\r\nConnection: close\r\n\r\n" +
                              r.body;
      ::send(c, out.data(), out.size(), MSG_NOSIGNAL);
      ::close(c);
    }
  }
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  mutable std::mutex mutex_;
  std::vector<CannedReply> replies_;
  std::size_t next_ = 0;
  std::vector<Request> requests_;
};

}  // namespace modex::testing
