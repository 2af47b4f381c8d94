//! The console's HTTP server: the page, its event stream and its actions.
//!
//! - `GET /`, `/app.js`, `/style.css`: the page, embedded in the binary (it
//!   loads nothing from anywhere else; its content security policy says so
//!   to the browser too).
//! - `GET /api/events`: server-sent events, one `init` (layout and trails)
//!   then a `frame` for every newer state, at most
//!   [`FRAME_RATE`](crate::view::FRAME_RATE) a second; a page that falls
//!   behind skips to the newest frame. A reconnecting page gets a fresh
//!   `init` and the current frame: that is its resynchronisation.
//! - `GET /api/state`: the latest frame.
//! - `POST /api/action`: one JSON action ([`crate::request`]), answered
//!   once the station has: 200 accepted, 400 malformed or meaningless, 404
//!   no such open alert, 409 refused by the station (with its reason), 413
//!   body over [`BODY_LIMIT`], 504 no answer within [`ANSWER_TIMEOUT`].
//!
//! Access: on a loopback address without a token anyone of this machine
//! may connect (like the terminal console); with a token (required on any
//! other address) every request must carry it, as `?token=`,
//! `Authorization: Bearer` or the cookie the server sets on the first
//! request that carried it (so the page's own assets and event stream need
//! no script to pass it on), or gets 401. The listen address follows the
//! project's address rule (explicit unicast IPv4, never a wildcard). No
//! request can panic the server: every refusal is an answer.

use std::convert::Infallible;
use std::net::SocketAddrV4;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use futures_util::stream::{self, Stream, StreamExt};
use serde_json::json;

use crate::hub::{ErrorBody, Hub, Outcome};
use crate::request::{ActionRequest, BODY_LIMIT, RequestError};

/// How long a page waits for the station's answer to an action.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);
/// Keep-alive comment interval of the event stream.
const KEEP_ALIVE: Duration = Duration::from_secs(15);

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");
/// The page may load and connect to nothing but this server.
const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; \
connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A non-loopback address without a token.
    #[error(
        "--listen {0}: a non-loopback address needs a token (--token, or let the console make one)"
    )]
    TokenRequired(SocketAddrV4),
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddrV4,
        /// The OS error.
        source: std::io::Error,
    },
    /// No runtime or no random token.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// A running console server; [`ConsoleServer::stop`] ends it.
pub struct ConsoleServer {
    runtime: Option<tokio::runtime::Runtime>,
    addr: SocketAddrV4,
    token: Option<Arc<str>>,
}

#[derive(Clone)]
struct App {
    hub: Arc<Hub>,
    token: Option<Arc<str>>,
}

impl ConsoleServer {
    /// Binds `addr` and serves `hub` on threads of its own. `token` is
    /// required on a non-loopback address.
    pub fn start(
        hub: Arc<Hub>,
        addr: SocketAddrV4,
        token: Option<String>,
    ) -> Result<Self, ServeError> {
        if token.is_none() && !addr.ip().is_loopback() {
            return Err(ServeError::TokenRequired(addr));
        }
        let token: Option<Arc<str>> = token.map(Arc::from);
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("console-http")
            .enable_all()
            .build()?;
        let listener = std::net::TcpListener::bind(addr)
            .and_then(|l| l.set_nonblocking(true).map(|()| l))
            .map_err(|source| ServeError::Bind { addr, source })?;
        let app = App { hub, token: token.clone() };
        let router = router(app);
        runtime.spawn(async move {
            match tokio::net::TcpListener::from_std(listener) {
                Ok(l) => {
                    if let Err(e) = axum::serve(l, router).await {
                        tracing::error!("console server: {e}");
                    }
                }
                Err(e) => tracing::error!("console server: {e}"),
            }
        });
        Ok(Self { runtime: Some(runtime), addr, token })
    }

    /// The address served.
    pub fn addr(&self) -> SocketAddrV4 {
        self.addr
    }

    /// The page's address, with its token.
    pub fn url(&self) -> String {
        match &self.token {
            Some(t) => format!("http://{}/?token={t}", self.addr),
            None => format!("http://{}/", self.addr),
        }
    }

    /// Stops serving (open event streams are cut; pages show the console
    /// gone and try to reconnect).
    pub fn stop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_secs(1));
        }
    }
}

impl Drop for ConsoleServer {
    fn drop(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

/// A fresh random token (128 bits from the OS, hex).
pub fn generate_token() -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn router(app: App) -> Router {
    Router::new()
        .route("/", get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }))
        .route("/app.js", get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }))
        .route("/style.css", get(|| async { asset("text/css; charset=utf-8", STYLE_CSS) }))
        .route("/api/events", get(events))
        .route("/api/state", get(state))
        .route("/api/action", post(action))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such page", None, None) })
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(middleware::from_fn_with_state(app.clone(), check_token))
        .with_state(app)
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    let mut r = body.into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(header::CONTENT_SECURITY_POLICY, HeaderValue::from_static(CSP));
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

fn error(status: StatusCode, msg: &str, refusal: Option<&str>, by: Option<&str>) -> Response {
    (status, axum::Json(ErrorBody { error: msg, refusal, by })).into_response()
}

/// The cookie that carries the token after the first request.
const COOKIE: &str = "swarm_console_token";

/// Refuses a request without the token (when one is set); gives the page
/// the token's cookie.
async fn check_token(State(app): State<App>, request: Request, next: Next) -> Response {
    let Some(token) = app.token.clone() else { return next.run(request).await };
    if !carries(request.headers(), request.uri().query(), &token) {
        return error(StatusCode::UNAUTHORIZED, "this console needs its token", None, None);
    }
    let mut response = next.run(request).await;
    let cookie = format!("{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict");
    if let Ok(v) = HeaderValue::from_str(&cookie) {
        response.headers_mut().insert(header::SET_COOKIE, v);
    }
    response
}

/// Whether the request carries `token` as `Authorization: Bearer`,
/// `?token=` or the cookie.
fn carries(headers: &HeaderMap, query: Option<&str>, token: &str) -> bool {
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let queried =
        query.into_iter().flat_map(|q| q.split('&')).find_map(|kv| kv.strip_prefix("token="));
    let cookie_prefix = format!("{COOKIE}=");
    let cookies = headers
        .get_all(header::COOKIE)
        .into_iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().strip_prefix(cookie_prefix.as_str()));
    bearer
        .into_iter()
        .chain(queried)
        .chain(cookies)
        .any(|given| same(given.as_bytes(), token.as_bytes()))
}

/// Compares in time independent of where the first difference lies.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn events(State(app): State<App>) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let init = Event::default().event("init").data(app.hub.init_json());
    let mut frames = app.hub.frames();
    // The current frame goes out first, then every newer one.
    frames.mark_changed();
    let updates = stream::unfold(frames, |mut rx| async move {
        loop {
            rx.changed().await.ok()?;
            let json = rx.borrow_and_update().clone();
            if !json.is_empty() {
                return Some((Ok(Event::default().event("frame").data(&*json)), rx));
            }
        }
    });
    Sse::new(stream::once(async { Ok(init) }).chain(updates))
        .keep_alive(KeepAlive::new().interval(KEEP_ALIVE))
}

async fn state(State(app): State<App>) -> Response {
    let json = app.hub.latest();
    if json.is_empty() {
        return error(StatusCode::SERVICE_UNAVAILABLE, "no frame yet", None, None);
    }
    ([(header::CONTENT_TYPE, "application/json")], json.to_string()).into_response()
}

async fn action(
    State(app): State<App>,
    body: Result<Bytes, axum::extract::rejection::BytesRejection>,
) -> Response {
    // A refused body (over the limit, unreadable) still gets a JSON reason.
    let body = match body {
        Ok(b) => b,
        Err(e) => {
            return error(e.status(), &format!("body refused: {}", e.body_text()), None, None);
        }
    };
    let request = match ActionRequest::parse(&body) {
        Ok(r) => r,
        Err(e) => return refused(&e),
    };
    let answer = app.hub.submit(request);
    match tokio::time::timeout(ANSWER_TIMEOUT, answer).await {
        Ok(Ok(Outcome::Accepted { request, text })) => {
            axum::Json(json!({ "accepted": true, "request": request, "text": text }))
                .into_response()
        }
        Ok(Ok(Outcome::Refused(e))) => refused(&e),
        Ok(Ok(Outcome::Conflict { error: why, refusal, by })) => {
            let by = (!by.is_empty()).then_some(by.as_str());
            error(StatusCode::CONFLICT, &why, Some(&refusal), by)
        }
        Ok(Err(_)) => error(StatusCode::SERVICE_UNAVAILABLE, "the console is stopping", None, None),
        Err(_) => error(
            StatusCode::GATEWAY_TIMEOUT,
            &format!("the station did not answer within {} s", ANSWER_TIMEOUT.as_secs()),
            None,
            None,
        ),
    }
}

fn refused(e: &RequestError) -> Response {
    let status = match e {
        RequestError::Bad(_) => StatusCode::BAD_REQUEST,
        RequestError::NotFound(_) => StatusCode::NOT_FOUND,
    };
    error(status, &e.to_string(), None, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_token_is_found_in_a_header_or_the_query_and_compared_whole() {
        let mut h = HeaderMap::new();
        assert!(!carries(&h, None, "abc"));
        assert!(carries(&h, Some("x=1&token=abc"), "abc"));
        assert!(!carries(&h, Some("token=abcd"), "abc"));
        assert!(!carries(&h, Some("token=ab"), "abc"));
        h.insert(header::AUTHORIZATION, HeaderValue::from_static("Bearer abc"));
        assert!(carries(&h, None, "abc"));
        assert!(!carries(&h, None, "abd"));
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, HeaderValue::from_static("a=1; swarm_console_token=abc"));
        assert!(carries(&h, None, "abc"));
        assert!(!carries(&h, None, "abcd"));
    }

    #[test]
    fn tokens_are_random_and_long() {
        let (a, b) = (generate_token().unwrap(), generate_token().unwrap());
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
    }
}
