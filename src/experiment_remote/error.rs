//! [`RemoteError`]: what goes wrong between the supervisor and its remote workers (the transport, Zenoh
//! calls, payloads, no supervisor answering, an invalid worker id).

use crate::transport::TransportError;

/// What goes wrong between the supervisor and its remote workers.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error("cannot {what} on {key}: {message}")]
    Zenoh { what: &'static str, key: String, message: String },
    #[error("bad payload on {key}: {message}")]
    Payload { key: String, message: String },
    #[error(
        "no supervisor answered on {key} within {waited_s:.1} s (is `explore experiment --listen` running?)"
    )]
    NoSupervisor { key: String, waited_s: f64 },
    #[error("invalid worker id \"{0}\": use letters, digits, '-', '_' or '.'")]
    WorkerId(String),
    #[error("cannot start the Zenoh runtime: {0}")]
    Runtime(String),
}

pub(crate) fn zenoh_err<'a>(
    what: &'static str,
    key: &'a str,
) -> impl FnOnce(zenoh::Error) -> RemoteError + 'a {
    move |e| RemoteError::Zenoh { what, key: key.to_string(), message: e.to_string() }
}
