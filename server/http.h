#pragma once
/// HTTP behind a small interface: handlers are plain functions of plain
/// structs, testable without sockets. The server is the project's own
/// (server/http/, with the parser in http_parser.h and multipart.h):
///   - http/message.h   Request, Response and their helpers;
///   - http/router.h    Router: routes, path parameters, middleware;
///   - http/server.h    HttpServer and its options.
/// Inside the server: http/reactor.h (the epoll loop and its connections,
/// http/connection.h), http/workers.h (the handler threads) and
/// http/heap_trimmer.h.

#include "server/http/message.h"
#include "server/http/router.h"
#include "server/http/server.h"
