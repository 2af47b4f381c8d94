//! Where the console's bus loop and its web server meet.
//!
//! The bus loop owns the ports and the alert board; the server owns the
//! connections. Between them: the [`ConsoleView`] behind a lock (the loop
//! writes it, a page that connects reads its layout and trails), the latest
//! frame as JSON in a watch channel (every page stream sends the newest one
//! and skips any it had no time for: that is the coalescing, together with
//! the loop's [`FRAME_RATE`](crate::view::FRAME_RATE)), and a queue of the
//! pages' action requests, each with the channel its answer goes back on.
//! Neither side ever waits for the other beyond a short lock.

use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use serde::Serialize;
use swarm_runtime::msg::ActionReply;
use tokio::sync::{oneshot, watch};

use crate::request::{ActionRequest, RequestError};
use crate::view::{ConsoleView, Frame};

/// How a page's request ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The station accepted it.
    Accepted {
        /// The request id the action carried.
        request: u64,
        /// The console's line for it.
        text: String,
    },
    /// Refused before it reached the station.
    Refused(RequestError),
    /// The station refused it.
    Conflict {
        /// The station's reason.
        error: String,
        /// The refusal code, in the wire's words.
        refusal: String,
        /// The operator the refusal names (the holder, the responder).
        by: String,
    },
}

impl Outcome {
    /// The outcome of the station's reply `r`.
    pub fn of_reply(r: &ActionReply) -> Self {
        if r.accepted {
            Outcome::Accepted {
                request: r.request,
                text: swarm_operator::console::describe_reply(r),
            }
        } else {
            Outcome::Conflict {
                error: r.text_str().to_string(),
                refusal: swarm_operator::console::snake_case(&format!("{:?}", r.refusal)),
                by: r.by.as_str().to_string(),
            }
        }
    }
}

/// A page's request waiting for the bus loop.
#[derive(Debug)]
pub struct Pending {
    /// What the page asked.
    pub request: ActionRequest,
    answer: oneshot::Sender<Outcome>,
}

impl Pending {
    /// Answers the page (a page that gave up is not an error).
    pub fn answer(self, outcome: Outcome) {
        let _ = self.answer.send(outcome);
    }
}

/// The shared half: what the server reads and the loop writes.
#[derive(Debug)]
pub struct Hub {
    view: Mutex<ConsoleView>,
    frames: watch::Sender<Arc<str>>,
    requests: Mutex<Sender<Pending>>,
}

/// The loop's half of the request queue.
#[derive(Debug)]
pub struct Requests {
    queue: Receiver<Pending>,
}

impl Requests {
    /// The next request waiting, if any.
    pub fn try_next(&self) -> Option<Pending> {
        self.queue.try_recv().ok()
    }
}

impl Hub {
    /// A hub around `view`, and the loop's end of its request queue.
    pub fn new(view: ConsoleView) -> (Arc<Self>, Requests) {
        let (tx, rx) = mpsc::channel();
        let (frames, _) = watch::channel(Arc::from(""));
        let hub = Self { view: Mutex::new(view), frames, requests: Mutex::new(tx) };
        (Arc::new(hub), Requests { queue: rx })
    }

    /// The view, locked (a panic elsewhere never locks the console out).
    pub fn view(&self) -> MutexGuard<'_, ConsoleView> {
        self.view.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Makes `frame` the one every page gets next.
    pub fn publish(&self, frame: &Frame) {
        match serde_json::to_string(frame) {
            Ok(json) => {
                self.frames.send_replace(Arc::from(json));
            }
            Err(e) => tracing::error!("cannot write a frame: {e}"),
        }
    }

    /// The latest frame's JSON ("" before the first).
    pub fn latest(&self) -> Arc<str> {
        self.frames.borrow().clone()
    }

    /// A receiver of every newer frame.
    pub fn frames(&self) -> watch::Receiver<Arc<str>> {
        self.frames.subscribe()
    }

    /// The layout and trails as JSON, for a page that connects.
    pub fn init_json(&self) -> String {
        let init = self.view().init();
        serde_json::to_string(&init).unwrap_or_else(|_| "{}".into())
    }

    /// Hands `request` to the loop; the receiver yields its outcome (or
    /// closes if the loop has stopped).
    pub fn submit(&self, request: ActionRequest) -> oneshot::Receiver<Outcome> {
        let (answer, outcome) = oneshot::channel();
        let queue = self.requests.lock().unwrap_or_else(PoisonError::into_inner);
        // A stopped loop drops the request and so closes `outcome`.
        let _ = queue.send(Pending { request, answer });
        outcome
    }
}

/// JSON body of an error answer.
#[derive(Debug, Serialize)]
pub(crate) struct ErrorBody<'a> {
    pub error: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refusal: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub by: Option<&'a str>,
}
