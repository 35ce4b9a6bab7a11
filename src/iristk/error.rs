//! Why the link to the IrisTK broker was dropped or could not be made: each cause its own variant, with the
//! operating system's error kept as its source. The words are the status line's and the recording's.

use std::net::SocketAddr;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{address}: {source}")]
    Resolve {
        address: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{address}: no address")]
    NoAddress { address: String },
    #[error("{addr}: {source}")]
    Connect {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("{address} took the connection but did not say CONNECTED within {} s", .within.as_secs())]
    NoHandshake { address: String, within: Duration },
    #[error("sending {event}: {source}")]
    Send {
        event: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the broker closed the connection")]
    Closed,
    #[error("the broker's connection failed: {0}")]
    Read(#[source] std::io::Error),
    #[error("the broker's connection: {0}")]
    Setup(#[source] std::io::Error),
    #[error("a line of more than {max} bytes from the broker")]
    LineTooLong { max: usize },
    #[error("the broker sent {0}")]
    BadHeader(#[source] super::wire::HeaderError),
    #[error(
        "half an event from the broker: {got} of the {length} bytes of {name} came, and no more within \
         {} s", .within.as_secs_f64()
    )]
    HalfEvent {
        name: String,
        length: usize,
        got: usize,
        within: Duration,
    },
    #[error(
        "half a line from the broker: {bytes} bytes without its end, and no more within {} s",
        .within.as_secs_f64()
    )]
    HalfLine { bytes: usize, within: Duration },
}
