// Hostile and odd clients over raw sockets: slow heads and bodies, broken
// framing, oversized heads and bodies, pipelining and half-closed
// connections. The server must stay responsive, answer each at once with
// its status, and never let a client hold a worker thread by being slow.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <chrono>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "http_test_support.h"

using namespace deform;
using namespace deform::test;

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

/// "At once": well under any of the server's timeouts, with room for a
/// loaded machine.
constexpr milliseconds kPrompt{1000};

/// A response read off a raw connection.
struct RawResponse {
  int status = 0;
  std::string head;
  std::string body;

  std::string header(const std::string& name) const {
    const std::string key = "\r\n" + name + ": ";
    const std::size_t at = head.find(key);
    if (at == std::string::npos) return {};
    const std::size_t begin = at + key.size();
    return head.substr(begin, head.find("\r\n", begin) - begin);
  }
  Json json() const { return Json::parse(body, nullptr, false); }
};

/// A blocking loopback TCP connection with reads bounded in time.
class RawConnection {
 public:
  explicit RawConnection(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  ~RawConnection() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawConnection(const RawConnection&) = delete;
  RawConnection& operator=(const RawConnection&) = delete;

  bool connected() const { return connected_; }

  /// Sends all of `bytes`; false when the connection refuses them.
  bool send(std::string_view bytes) {
    while (!bytes.empty()) {
      const ssize_t n = ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL);
      if (n <= 0) return false;
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
    return true;
  }

  void shutdownWrite() { ::shutdown(fd_, SHUT_WR); }

  /// The next response (a 100 Continue counts as one), or nothing if none
  /// is complete within `timeout`. The answer to a HEAD has no body,
  /// whatever its Content-Length says.
  std::optional<RawResponse> readResponse(milliseconds timeout = milliseconds(5000),
                                          bool toHead = false) {
    const Clock::time_point deadline = Clock::now() + timeout;
    std::size_t end;
    while ((end = buffer_.find("\r\n\r\n")) == std::string::npos)
      if (!fill(deadline)) return std::nullopt;
    // Taken from the buffer only when whole: a later call may finish it.
    RawResponse response;
    response.head = buffer_.substr(0, end + 2);
    if (response.head.rfind("HTTP/1.1 ", 0) != 0) return std::nullopt;
    response.status = std::stoi(response.head.substr(9, 3));
    const std::string length = response.header("Content-Length");
    const std::size_t size = length.empty() || toHead ? 0 : std::stoul(length);
    while (buffer_.size() < end + 4 + size)
      if (!fill(deadline)) return std::nullopt;
    response.body = buffer_.substr(end + 4, size);
    buffer_.erase(0, end + 4 + size);
    return response;
  }

  /// Whether the server closes the connection within `timeout` (bytes
  /// before the end are dropped).
  bool closedWithin(milliseconds timeout) {
    const Clock::time_point deadline = Clock::now() + timeout;
    while (fill(deadline)) buffer_.clear();
    return eof_;
  }

 private:
  /// Reads what arrives before `deadline`; false at the end of the stream,
  /// an error or the deadline.
  bool fill(Clock::time_point deadline) {
    const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left)) <= 0) return false;
    char chunk[65536];
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n <= 0) {
      eof_ = true;
      return false;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
    return true;
  }

  int fd_ = -1;
  bool connected_ = false;
  bool eof_ = false;
  std::string buffer_;
};

std::string getRequest(const std::string& path, const std::string& extra = "") {
  return "GET " + path + " HTTP/1.1\r\nHost: test\r\n" + extra + "\r\n";
}

std::string postHead(const std::string& path, const std::string& fields) {
  return "POST " + path + " HTTP/1.1\r\nHost: test\r\nContent-Type: application/json\r\n" + fields +
         "\r\n";
}

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

TEST_CASE("Hundreds of clients dripping a head byte a second hold no worker",
          "[http][hostile][slow]") {
  TestServerOptions options;
  options.threads = 4;
  TestServer server(options);
  constexpr int kSlowClients = 400;
  std::vector<std::unique_ptr<RawConnection>> slow;
  for (int k = 0; k < kSlowClients; ++k) {
    slow.push_back(std::make_unique<RawConnection>(server.port()));
    REQUIRE(slow.back()->connected());
    REQUIRE(slow.back()->send("POST /v1/shapes HTTP/1.1\r\nHost: test\r\nX-Slow: "));
  }
  std::atomic<bool> stop{false};
  std::thread dripper([&] {
    while (!stop) {
      for (auto& connection : slow) connection->send("a");
      for (int i = 0; i < 10 && !stop; ++i) std::this_thread::sleep_for(milliseconds(100));
    }
  });

  ApiClient client(server.port());
  double slowestHealth = 0;
  for (int k = 0; k < 4; ++k) {
    const Clock::time_point start = Clock::now();
    const Reply health = ApiClient(server.port()).get("/healthz");
    slowestHealth = std::max(slowestHealth, msSince(start));
    CHECK(health.status == 200);
    std::this_thread::sleep_for(milliseconds(500));
  }
  // Another session works as usual meanwhile.
  const std::string id = createShape(client, bar());
  setPins(client, id, barEndPins());
  const Reply deformed = client.post(shapePath(id, "/deform"), deformBody(barSwingTargets()));
  stop = true;
  dripper.join();
  INFO("slowest /healthz: " << slowestHealth << " ms");
  CHECK(slowestHealth < 1000);
  CHECK(deformed.status == 200);
  CHECK(server.queueStats().queued == 0);
}

TEST_CASE("A head still arriving at the head deadline is answered 408 and closed",
          "[http][hostile]") {
  TestServerOptions options;
  options.headerTimeout = milliseconds(1500);
  TestServer server(options);

  RawConnection dripping(server.port());
  RawConnection idle(server.port());
  REQUIRE(dripping.connected());
  REQUIRE(idle.connected());
  const Clock::time_point start = Clock::now();
  std::optional<RawResponse> response;
  // A byte every 100 ms (the head would take 3.7 s): each one would have
  // restarted a read timeout.
  const std::string head = getRequest("/healthz");
  for (std::size_t i = 0; i < head.size() - 2 && !response && msSince(start) < 5000; ++i) {
    dripping.send(head.substr(i, 1));
    response = dripping.readResponse(milliseconds(100));
  }
  const double answeredAfter = msSince(start);
  REQUIRE(response);
  CHECK(response->status == 408);
  CHECK(response->header("Connection") == "close");
  CHECK(response->json()["error"]["code"] == "invalid_field");
  CHECK(answeredAfter > 1200);
  CHECK(answeredAfter < 3500);
  CHECK(dripping.closedWithin(milliseconds(3000)));
  // A connection that sent nothing is closed by then too, silently.
  CHECK(idle.closedWithin(milliseconds(1000)));
  CHECK_FALSE(idle.readResponse(milliseconds(10)));
}

TEST_CASE("A body arriving too slowly is answered 408 and closed", "[http][hostile]") {
  TestServerOptions options;
  options.bodyTimeout = milliseconds(1000);
  options.minBodyBytesPerSecond = 1000;
  TestServer server(options);
  RawConnection connection(server.port());
  REQUIRE(connection.send(postHead("/v1/shapes", "Content-Length: 100000\r\n")));
  const Clock::time_point start = Clock::now();
  std::optional<RawResponse> response;
  while (!response && msSince(start) < 6000) {
    connection.send("{");
    response = connection.readResponse(milliseconds(200));
  }
  REQUIRE(response);
  CHECK(response->status == 408);
  CHECK(msSince(start) > 900);
  CHECK(msSince(start) < 4000);
}

TEST_CASE("Broken or ambiguous framing is answered at once, then the connection closes",
          "[http][hostile]") {
  TestServerOptions options;
  options.maxBodyBytes = 1 << 20;
  TestServer server(options);
  struct Case {
    const char* what;
    std::string request;
    int status;
  };
  const std::vector<Case> cases = {
      {"a negative Content-Length", postHead("/v1/shapes", "Content-Length: -1\r\n"), 400},
      {"Content-Length 2^64 - 1",
       postHead("/v1/shapes", "Content-Length: 18446744073709551615\r\n"), 413},
      {"Content-Length in exponent form", postHead("/v1/shapes", "Content-Length: 1e20\r\n"), 400},
      {"Content-Length with a plus sign",
       postHead("/v1/shapes", "Content-Length: +5\r\n") + "{}{}{", 400},
      {"Content-Length of two numbers", postHead("/v1/shapes", "Content-Length: 5 5\r\n") + "{}{}{",
       400},
      {"two different Content-Length fields",
       postHead("/v1/shapes", "Content-Length: 2\r\nContent-Length: 5\r\n") + "{}{}{", 400},
      {"Content-Length over the limit, body not sent",
       postHead("/v1/shapes", "Content-Length: 10485760\r\n"), 413},
      {"Content-Length with Transfer-Encoding",
       postHead("/v1/shapes", "Content-Length: 5\r\nTransfer-Encoding: chunked\r\n") + "0\r\n\r\n",
       400},
      {"gzip under chunked", postHead("/v1/shapes", "Transfer-Encoding: gzip, chunked\r\n"), 501},
      {"a bad chunk size", postHead("/v1/shapes", "Transfer-Encoding: chunked\r\n") + "zz\r\n",
       400},
      {"two Authorization fields",
       getRequest("/v1/shapes", "Authorization: Bearer a\r\nAuthorization: Bearer b\r\n"), 400},
      {"two Host fields", getRequest("/v1/shapes", "Host: other\r\n"), 400},
      {"a folded field", getRequest("/v1/shapes", "X-A: b\r\n c\r\n"), 400},
      {"HTTP/2.0 in the request line", "GET / HTTP/2.0\r\nHost: test\r\n\r\n", 505},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    RawConnection connection(server.port());
    REQUIRE(connection.send(c.request));
    const Clock::time_point start = Clock::now();
    const std::optional<RawResponse> response = connection.readResponse(milliseconds(5000));
    REQUIRE(response);
    CHECK(msSince(start) < kPrompt.count());
    CHECK(response->status == c.status);
    CHECK(response->header("Connection") == "close");
    const Json body = response->json();
    CHECK(body["error"]["code"] == (c.status == 413   ? "payload_too_large"
                                    : c.status >= 500 ? "internal"
                                                      : "invalid_field"));
    CHECK_FALSE(body["error"]["message"].get<std::string>().empty());
    CHECK(connection.closedWithin(milliseconds(3000)));
  }
}

TEST_CASE("A chunked body is refused with 413 once it passes the limit, before it ends",
          "[http][hostile]") {
  TestServerOptions options;
  options.maxBodyBytes = 1 << 20;
  TestServer server(options);
  RawConnection connection(server.port());
  REQUIRE(connection.send(postHead("/v1/shapes", "Transfer-Encoding: chunked\r\n")));
  // 2 MiB in 64 KiB chunks, and no last chunk: the server must not wait for the end.
  const std::string chunk = "10000\r\n" + std::string(65536, ' ') + "\r\n";
  const Clock::time_point start = Clock::now();
  for (int k = 0; k < 32; ++k)
    if (!connection.send(chunk)) break;
  const std::optional<RawResponse> response = connection.readResponse(milliseconds(5000));
  REQUIRE(response);
  CHECK(msSince(start) < kPrompt.count());
  CHECK(response->status == 413);
  CHECK(response->json()["error"]["code"] == "payload_too_large");
  CHECK(connection.closedWithin(milliseconds(4000)));
}

TEST_CASE("A head of 100,000 lines is answered 431 without being read whole", "[http][hostile]") {
  TestServer server;
  RawConnection connection(server.port());
  REQUIRE(connection.connected());
  std::string head = "GET /healthz HTTP/1.1\r\nHost: test\r\n";
  for (int k = 0; k < 100'000; ++k) head += "X-Line-" + std::to_string(k) + ": v\r\n";
  head += "\r\n";
  const Clock::time_point start = Clock::now();
  // From another thread: the server stops reading, so the send may block.
  std::thread sender([&] { connection.send(head); });
  const std::optional<RawResponse> response = connection.readResponse(milliseconds(5000));
  const double answeredAfter = msSince(start);
  connection.shutdownWrite();
  sender.join();
  REQUIRE(response);
  CHECK(answeredAfter < kPrompt.count());
  CHECK(response->status == 431);
  CHECK(response->json()["error"]["code"] == "invalid_field");
}

TEST_CASE("Pipelined requests are all answered, in order", "[http][hostile]") {
  TestServer server;
  const std::string mesh = meshBody(bar()).dump();
  RawConnection connection(server.port());
  REQUIRE(connection.send(
      getRequest("/healthz") +
      postHead("/v1/shapes", "Content-Length: " + std::to_string(mesh.size()) + "\r\n") + mesh +
      getRequest("/v1/shapes") + getRequest("/no/such/path")));
  const std::optional<RawResponse> health = connection.readResponse();
  const std::optional<RawResponse> created = connection.readResponse();
  const std::optional<RawResponse> listed = connection.readResponse();
  const std::optional<RawResponse> missing = connection.readResponse();
  REQUIRE(health);
  REQUIRE(created);
  REQUIRE(listed);
  REQUIRE(missing);
  CHECK(health->status == 200);
  CHECK(health->json()["status"] == "ok");
  CHECK(created->status == 201);
  CHECK(listed->status == 200);
  CHECK(listed->json()["shapes"].size() == 1);
  CHECK(missing->status == 404);
  // Still open for more.
  REQUIRE(connection.send(getRequest("/healthz")));
  const std::optional<RawResponse> again = connection.readResponse();
  REQUIRE(again);
  CHECK(again->status == 200);
}

TEST_CASE("A client that half-closes after its request still gets the answer", "[http][hostile]") {
  TestServer server;
  int answered = 0;
  constexpr int kTries = 20;
  for (int k = 0; k < kTries; ++k) {
    RawConnection connection(server.port());
    REQUIRE(connection.send(getRequest(k % 2 ? "/v1/shapes" : "/healthz")));
    connection.shutdownWrite();
    const std::optional<RawResponse> response = connection.readResponse(milliseconds(3000));
    if (response && response->status == 200) ++answered;
    CHECK(connection.closedWithin(milliseconds(3000)));
  }
  CHECK(answered == kTries);
}

TEST_CASE("Expect: 100-continue is answered before the body, or refused at once",
          "[http][hostile]") {
  TestServerOptions options;
  options.maxBodyBytes = 1 << 20;
  TestServer server(options);
  const std::string mesh = meshBody(bar()).dump();
  {
    RawConnection connection(server.port());
    REQUIRE(connection.send(postHead("/v1/shapes", "Expect: 100-continue\r\nContent-Length: " +
                                                       std::to_string(mesh.size()) + "\r\n")));
    const std::optional<RawResponse> proceed = connection.readResponse(kPrompt);
    REQUIRE(proceed);
    CHECK(proceed->status == 100);
    REQUIRE(connection.send(mesh));
    const std::optional<RawResponse> created = connection.readResponse();
    REQUIRE(created);
    CHECK(created->status == 201);
  }
  {
    RawConnection connection(server.port());
    REQUIRE(connection.send(
        postHead("/v1/shapes", "Expect: 100-continue\r\nContent-Length: 2000000\r\n")));
    const std::optional<RawResponse> refused = connection.readResponse(kPrompt);
    REQUIRE(refused);
    CHECK(refused->status == 413);
  }
}

TEST_CASE("HTTP/1.0 connections close unless kept alive", "[http][hostile]") {
  TestServer server;
  {
    RawConnection connection(server.port());
    REQUIRE(connection.send("GET /healthz HTTP/1.0\r\n\r\n"));
    const std::optional<RawResponse> response = connection.readResponse();
    REQUIRE(response);
    CHECK(response->status == 200);
    CHECK(response->header("Connection") == "close");
    CHECK(connection.closedWithin(milliseconds(1000)));
  }
  {
    RawConnection connection(server.port());
    REQUIRE(connection.send("GET /healthz HTTP/1.0\r\nConnection: keep-alive\r\n\r\n"));
    const std::optional<RawResponse> first = connection.readResponse();
    REQUIRE(first);
    CHECK(first->header("Connection") == "keep-alive");
    REQUIRE(connection.send("HEAD /healthz HTTP/1.0\r\n\r\n"));
    const std::optional<RawResponse> second = connection.readResponse(milliseconds(5000), true);
    REQUIRE(second);
    CHECK(second->status == 200);
    CHECK(second->body.empty());  // HEAD: the length of a body not sent
    CHECK_FALSE(second->header("Content-Length").empty());
  }
}

TEST_CASE("Connections past the limit are answered 503 and closed", "[http][hostile]") {
  TestServerOptions options;
  options.maxConnections = 20;
  TestServer server(options);
  std::vector<std::unique_ptr<RawConnection>> open;
  for (int k = 0; k < 20; ++k) {
    open.push_back(std::make_unique<RawConnection>(server.port()));
    REQUIRE(open.back()->connected());
  }
  // Let the server accept them all.
  std::this_thread::sleep_for(milliseconds(200));
  RawConnection extra(server.port());
  const std::optional<RawResponse> refused = extra.readResponse(kPrompt);
  REQUIRE(refused);
  CHECK(refused->status == 503);
  CHECK(refused->json()["error"]["code"] == "overloaded");
  open.clear();
  std::this_thread::sleep_for(milliseconds(200));
  CHECK(ApiClient(server.port()).get("/healthz").status == 200);
}

TEST_CASE("A malformed multipart/form-data body is a 400 in the error shape", "[http][hostile]") {
  TestServer server;
  ApiClient client(server.port());
  expectError(client.sendRaw("POST", "/v1/shapes", "no parts here",
                             "multipart/form-data; boundary=----Xy12"),
              400, "invalid_field", "<none>");
  expectError(client.sendRaw("POST", "/v1/shapes", "------Xy12\r\n\r\nx\r\n------Xy12--",
                             "multipart/form-data"),
              400, "invalid_field", "<none>");
  // The connection stays usable: the body was read whole.
  CHECK(client.get("/healthz").status == 200);
}
