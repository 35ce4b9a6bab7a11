//! One broker connection's reader: its thread cuts the broker's bytes into messages, gives every message a
//! deadline (begun, it must arrive whole within [`MESSAGE_DEADLINE`], or the link is dropped), and holds the
//! events kaspar-teach takes to the link's allowances before they reach the client's queue, so that a peer
//! that floods, stalls or sends half an event costs the session nothing.

use super::*;
use crate::buttons::rate::{RateLimit, dropped_message};
use events::Taken;

/// A message begun (its first byte came) must be whole this long after: a header line and, for an event, its
/// body of the length announced. A broker silent between messages is never timed out.
pub const MESSAGE_DEADLINE: Duration = Duration::from_secs(2);

/// How often a reader waiting for bytes looks at its deadline.
const POLL: Duration = Duration::from_millis(100);

/// The link's allowances, shared by its readers (which spend them) and the client thread (which grants the
/// presses the session announced it awaits and says once a second what was dropped).
#[derive(Debug, Default)]
pub(super) struct Limits {
    presses: RateLimit,
    stops: RateLimit,
    commands: RateLimit,
}

impl Limits {
    /// Whether one more event of this kind may pass at `now`.
    fn admit(&mut self, taken: Taken, now: Duration) -> bool {
        match taken {
            Taken::Press => self.presses.admit(now),
            Taken::Stop => self.stops.admit(now),
            Taken::Command => self.commands.admit(now),
        }
    }

    /// The session waits for a press: one more may pass, unless the peer floods.
    pub(super) fn grant_press(&mut self, now: Duration) {
        self.presses.grant(now);
    }

    /// The warnings due at `now` (at most one a second for each kind), or, with `now` `None`, everything not
    /// yet told.
    pub(super) fn dropped(&mut self, now: Option<Duration>) -> Vec<String> {
        [
            ("presses", &mut self.presses),
            ("stops (action.kaspar.stop)", &mut self.stops),
            (
                "commands (action.kaspar.pause, resume, gesture, pose)",
                &mut self.commands,
            ),
        ]
        .into_iter()
        .filter_map(|(what, limit)| {
            let n = match now {
                Some(now) => limit.summary(now),
                None => limit.rest(),
            }?;
            Some(dropped_message(n, what, "the broker", limit.per_second()))
        })
        .collect()
    }
}

/// A connection's bytes as they come, cut into messages.
#[derive(Debug, Default)]
pub(super) struct Framer {
    buf: Vec<u8>,
    /// Where the first message not yet read starts in `buf`.
    pos: usize,
    /// When its first byte came.
    since: Option<Duration>,
}

impl Framer {
    /// Bytes that came at `now`.
    pub(super) fn push(&mut self, now: Duration, bytes: &[u8]) {
        self.buf.drain(..self.pos);
        self.pos = 0;
        if self.buf.is_empty() && !bytes.is_empty() {
            self.since = Some(now);
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next whole message, if one is there; an error is a stream that cannot be read on (a line or an
    /// event longer than the wire allows).
    pub(super) fn next(&mut self, now: Duration) -> Result<Option<FromBroker>, LinkError> {
        let rest = &self.buf[self.pos..];
        let Some(end) = rest
            .iter()
            .take(wire::MAX_LINE_BYTES)
            .position(|&b| b == b'\n')
        else {
            if rest.len() >= wire::MAX_LINE_BYTES {
                return Err(LinkError::LineTooLong {
                    max: wire::MAX_LINE_BYTES,
                });
            }
            return Ok(None);
        };
        let text = String::from_utf8_lossy(&rest[..end]);
        let (message, used) = match Header::parse(&text) {
            Ok(Header::Event { name, length }) => {
                let Some(body) = rest.get(end + 1..end + 1 + length) else {
                    return Ok(None);
                };
                (FromBroker::Event(name, body.to_vec()), end + 1 + length)
            }
            Ok(Header::Subscribe(f)) => (FromBroker::Subscribe(f), end + 1),
            Ok(Header::Connected) => (FromBroker::Connected, end + 1),
            Ok(other) => (
                FromBroker::Malformed(
                    "an unexpected line".into(),
                    format!("the broker sent {:?}", other.line().trim_end()),
                ),
                end + 1,
            ),
            // the body that follows cannot be told from the next lines
            Err(e @ wire::HeaderError::TooLong(_)) => return Err(LinkError::BadHeader(e)),
            Err(e) => (
                FromBroker::Malformed("a broker line".into(), e.to_string()),
                end + 1,
            ),
        };
        self.pos += used;
        // what is left came with the bytes that completed this message: the next one begins now
        self.since = (self.pos < self.buf.len()).then_some(now);
        Ok(Some(message))
    }

    /// Why the link is to be dropped at `now`: a message begun more than [`MESSAGE_DEADLINE`] ago and not whole.
    pub(super) fn overdue(&self, now: Duration) -> Option<LinkError> {
        let since = self.since?;
        if now.saturating_sub(since) <= MESSAGE_DEADLINE {
            return None;
        }
        let rest = &self.buf[self.pos..];
        let header = rest.iter().position(|&b| b == b'\n').and_then(|end| {
            match Header::parse(&String::from_utf8_lossy(&rest[..end])) {
                Ok(Header::Event { name, length }) => Some((name, length, rest.len() - end - 1)),
                _ => None,
            }
        });
        Some(match header {
            Some((name, length, got)) => LinkError::HalfEvent {
                name: crate::files::excerpt(&name, 80),
                length,
                got,
                within: MESSAGE_DEADLINE,
            },
            None => LinkError::HalfLine {
                bytes: rest.len(),
                within: MESSAGE_DEADLINE,
            },
        })
    }
}

/// What one connection's reader thread needs.
pub(super) struct Reader {
    pub(super) connection: u64,
    pub(super) tx: SyncSender<Input>,
    pub(super) limits: Arc<Mutex<Limits>>,
    pub(super) started: Instant,
    /// What was passed on already, to pass on a repeat at most once: the kinds of malformed input, the
    /// broker's CONNECTED, its last SUBSCRIBE.
    warned: HashSet<String>,
    connected: bool,
    subscribe: Option<String>,
}

impl Reader {
    pub(super) fn new(
        connection: u64,
        tx: SyncSender<Input>,
        limits: Arc<Mutex<Limits>>,
        started: Instant,
    ) -> Self {
        Self {
            connection,
            tx,
            limits,
            started,
            warned: HashSet::new(),
            connected: false,
            subscribe: None,
        }
    }

    /// Reads `stream` on its own thread until the broker goes, the link is dropped or a deadline passes.
    pub(super) fn spawn(self, stream: TcpStream) {
        let _ = std::thread::Builder::new()
            .name("iristk reader".into())
            .spawn(move || self.run(stream));
    }

    fn run(mut self, mut stream: TcpStream) {
        let mut framer = Framer::default();
        let mut chunk = vec![0u8; 64 * 1024];
        let why = match stream.set_read_timeout(Some(POLL)) {
            Ok(()) => loop {
                let gone = match stream.read(&mut chunk) {
                    Ok(0) => Some(LinkError::Closed),
                    Ok(n) => {
                        framer.push(self.started.elapsed(), &chunk[..n]);
                        match self.pass_on(&mut framer) {
                            Ok(true) => None,
                            Ok(false) => return, // the client went
                            Err(why) => Some(why),
                        }
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock
                                | std::io::ErrorKind::TimedOut
                                | std::io::ErrorKind::Interrupted
                        ) =>
                    {
                        None
                    }
                    Err(e) => Some(LinkError::Read(e)),
                };
                if let Some(why) = gone.or_else(|| framer.overdue(self.started.elapsed())) {
                    break why;
                }
            },
            Err(e) => LinkError::Setup(e),
        };
        let _ = self.send(FromBroker::Gone(why));
    }

    /// Every whole message in `framer`, within the allowances, to the client; `false` once it went.
    fn pass_on(&mut self, framer: &mut Framer) -> Result<bool, LinkError> {
        while let Some(message) = framer.next(self.started.elapsed())? {
            let pass = match &message {
                FromBroker::Event(name, _) => match events::taken(name) {
                    Some(taken) => self.limits.lock().admit(taken, self.started.elapsed()),
                    None => false, // not one kaspar-teach takes: ignored
                },
                FromBroker::Malformed(kind, _) => self.warned.insert(kind.clone()),
                FromBroker::Connected => !std::mem::replace(&mut self.connected, true),
                FromBroker::Subscribe(f) => {
                    self.subscribe.as_ref() != Some(f) && {
                        self.subscribe = Some(f.clone());
                        true
                    }
                }
                FromBroker::Gone(_) => true,
            };
            if pass && !self.send(message) {
                return Ok(false);
            }
        }
        Ok(true)
    }

    fn send(&self, message: FromBroker) -> bool {
        self.tx
            .send(Input::Broker {
                connection: self.connection,
                message,
            })
            .is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    fn event(f: &mut Framer, now: Duration) -> Option<(String, Vec<u8>)> {
        match f.next(now).unwrap() {
            Some(FromBroker::Event(name, body)) => Some((name, body)),
            None => None,
            Some(_) => panic!("not an event"),
        }
    }

    #[test]
    fn messages_come_whole_however_the_bytes_are_cut() {
        let mut f = Framer::default();
        let bytes = b"CONNECTED\nSUBSCRIBE a;b\nEVENT sense.button 5\nhelloEVENT x 0\n";
        // one byte at a time
        let mut got = Vec::new();
        for (i, b) in bytes.iter().enumerate() {
            f.push(ms(i as u64), &[*b]);
            while let Some(m) = f.next(ms(i as u64)).unwrap() {
                got.push(m);
            }
        }
        assert_eq!(got.len(), 4);
        assert!(matches!(&got[0], FromBroker::Connected));
        assert!(matches!(&got[1], FromBroker::Subscribe(s) if s == "a;b"));
        assert!(matches!(&got[2], FromBroker::Event(n, b) if n == "sense.button" && b == b"hello"));
        assert!(matches!(&got[3], FromBroker::Event(n, b) if n == "x" && b.is_empty()));
        assert!(f.overdue(ms(60_000)).is_none(), "nothing is pending");
        // all at once
        let mut f = Framer::default();
        f.push(ms(0), bytes);
        let mut n = 0;
        while f.next(ms(0)).unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, 4);
        assert!(f.since.is_none());
    }

    #[test]
    fn half_an_event_is_overdue_after_the_deadline_and_silence_never_is() {
        let mut f = Framer::default();
        assert!(
            f.overdue(ms(1_000_000)).is_none(),
            "a silent broker is fine"
        );
        f.push(ms(10_000), b"EVENT sense.button 1000000\n");
        f.push(ms(10_500), &vec![b'{'; 500_000]);
        assert_eq!(event(&mut f, ms(10_500)), None);
        assert!(f.overdue(ms(12_000)).is_none(), "within the deadline");
        let why = f.overdue(ms(12_001)).unwrap().to_string();
        assert!(
            why.contains("500000 of the 1000000 bytes of sense.button"),
            "{why}"
        );
        // half a line
        let mut f = Framer::default();
        f.push(ms(0), b"EVENT sense.but");
        assert!(f.next(ms(0)).unwrap().is_none());
        assert!(
            f.overdue(ms(2001))
                .unwrap()
                .to_string()
                .contains("half a line")
        );
        // a message that completes resets the deadline for the next one, which begins when its bytes came
        let mut f = Framer::default();
        f.push(ms(0), b"EVENT a 3\nab");
        f.push(ms(1900), b"cEVENT b 3\nx");
        assert!(event(&mut f, ms(1900)).is_some());
        assert_eq!(event(&mut f, ms(1900)), None);
        assert!(f.overdue(ms(3800)).is_none());
        assert!(f.overdue(ms(3901)).is_some());
        f.push(ms(3000), b"yz");
        assert_eq!(event(&mut f, ms(3000)), Some(("b".into(), b"xyz".to_vec())));
        assert!(f.overdue(ms(100_000)).is_none());
    }

    #[test]
    fn what_the_wire_does_not_allow_drops_the_link() {
        let mut f = Framer::default();
        f.push(ms(0), &vec![b'x'; wire::MAX_LINE_BYTES]);
        assert!(
            f.next(ms(0))
                .unwrap_err()
                .to_string()
                .contains("a line of more than")
        );
        let mut f = Framer::default();
        f.push(ms(0), b"EVENT sense.button 99999999\n{}");
        assert!(
            f.next(ms(0))
                .unwrap_err()
                .to_string()
                .contains("99999999 bytes")
        );
        // a line that is no header is a malformed message, and reading goes on
        let mut f = Framer::default();
        f.push(ms(0), b"HELLO\nCLOSE\nCONNECTED\n");
        assert!(matches!(f.next(ms(0)), Ok(Some(FromBroker::Malformed(..)))));
        assert!(matches!(f.next(ms(0)), Ok(Some(FromBroker::Malformed(..)))));
        assert!(matches!(f.next(ms(0)), Ok(Some(FromBroker::Connected))));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 2000,
            failure_persistence: None,
            ..Default::default()
        })]

        /// A broker's bytes of any kind, valid messages among damaged lines and random bytes, cut in pieces
        /// of any size: the framer never panics or reads past its buffer, a damaged line is a malformed
        /// message with a short reason, a half message is overdue with its reason, and reading stops only at
        /// what the wire does not allow (a line or an event too long), saying so.
        #[test]
        fn any_bytes_in_any_pieces_give_whole_messages_or_a_reason(
            parts in proptest::collection::vec(
                proptest::prop_oneof![
                    proptest::strategy::Just(b"CONNECTED\n".to_vec()),
                    proptest::strategy::Just(b"SUBSCRIBE sense.**\n".to_vec()),
                    proptest::strategy::Just(b"EVENT sense.button 5\nhello".to_vec()),
                    proptest::strategy::Just(b"EVENT x 2000000\n".to_vec()),
                    proptest::collection::vec(proptest::prelude::any::<u8>(), 0..80),
                ],
                0..12,
            ),
            cuts in proptest::collection::vec(1usize..50, 1..10),
        ) {
            let stream: Vec<u8> = parts.concat();
            let mut f = Framer::default();
            let mut rest = &stream[..];
            let mut t = 0;
            'feed: for &n in cuts.iter().cycle() {
                if rest.is_empty() {
                    break;
                }
                let (piece, more) = rest.split_at(n.min(rest.len()));
                rest = more;
                t += 1;
                f.push(ms(t), piece);
                loop {
                    proptest::prop_assert!(f.pos <= f.buf.len());
                    match f.next(ms(t)) {
                        Ok(Some(FromBroker::Event(name, body))) => {
                            proptest::prop_assert!(body.len() <= wire::MAX_EVENT_BYTES, "{name}");
                        }
                        Ok(Some(FromBroker::Malformed(kind, message))) => {
                            proptest::prop_assert!(!kind.is_empty() && message.len() < 1024);
                        }
                        Ok(Some(_)) => {}
                        Ok(None) => break,
                        Err(why) => {
                            let why = why.to_string();
                            proptest::prop_assert!(
                                why.contains("bytes (at most") || why.contains("a line of more than"),
                                "{why}"
                            );
                            break 'feed;
                        }
                    }
                }
                if let Some(why) = f.overdue(ms(t + 2001)) {
                    proptest::prop_assert!(why.to_string().starts_with("half a"), "{why}");
                }
            }
        }
    }

    #[test]
    fn the_allowances_are_kept_apart_and_told_once_a_second() {
        let mut l = Limits::default();
        let presses = (0..1000).filter(|_| l.admit(Taken::Press, ms(0))).count();
        assert_eq!(presses, 10);
        // a flood of presses holds back no stop and no command
        assert!(l.admit(Taken::Stop, ms(1)));
        assert!(l.admit(Taken::Command, ms(1)));
        assert!(l.dropped(Some(ms(999))).is_empty());
        let told = l.dropped(Some(ms(1000)));
        assert_eq!(
            told,
            vec![
                "990 presses from the broker dropped in the last second: more than 5 a second"
                    .to_string()
            ]
        );
        assert!(l.dropped(Some(ms(5000))).is_empty());
        let stops = (0..20).filter(|_| l.admit(Taken::Stop, ms(5000))).count();
        assert_eq!(stops, 10);
        let rest = l.dropped(None);
        assert_eq!(rest.len(), 1);
        assert!(rest[0].starts_with("10 stops (action.kaspar.stop) from the broker"));
    }
}
