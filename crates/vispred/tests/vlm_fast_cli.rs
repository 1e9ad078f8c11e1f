//! Network errors fail fast: a refused connection is not retried, and the retries that are
//! made say what they wait for.

mod common;

use common::vlm_server::{Fault, faulty_server, text, vispred};
use common::{Api, temp_dir};

#[test]
fn a_refused_connection_fails_at_once() {
    // A port that was just free: nothing listens on it.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let base = format!("http://127.0.0.1:{port}/v1");
    let o = vispred(
        &["vlm", "check", "--vlm", "openai:test-model", "--vlm-base-url", &base],
        &temp_dir("c"),
        "OPENAI_API_KEY",
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("connection refused after 1 attempt(s)"), "{t}");
    assert!(!t.contains("retrying"), "{t}");
}

#[test]
fn a_retry_says_what_it_waits_for() {
    let (base, log) = faulty_server(Api::OpenAi, |_| "Red".into(), |k| (k == 0).then_some(Fault::Status(503)));
    let o = vispred(
        &["vlm", "check", "--vlm", "openai:test-model", "--vlm-base-url", &base],
        &temp_dir("c"),
        "OPENAI_API_KEY",
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("HTTP 503") && t.contains("attempt 1 of 8, retrying in"), "{t}");
    assert!(t.contains("reply:    Red") && t.contains("(2 attempt(s))"), "{t}");
    assert_eq!(log.lock().unwrap().len(), 1);
}
