//! The IrisTK broker's wire protocol as plain functions of bytes: the header lines (`CONNECT`, `SUBSCRIBE`,
//! `CONNECTED`, `EVENT <name> <length>`, `CLOSE`), the event names' filters (`*`, `**`, `!`, `;`) and the JSON
//! of an event. Written from the protocol's description (IrisTK's broker and client are Java; there is no Rust
//! crate for it), so that the client and the test broker share one reading of it.

use serde_json::{Map, Value};

/// The longest event body read from a broker: an event is a few hundred bytes, a longer length is garbage.
pub const MAX_EVENT_BYTES: usize = 1 << 20;

/// The longest header line read from a broker.
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// The Java class IrisTK's modules expect in every event (they drop an event without it).
pub const EVENT_CLASS: &str = "iristk.system.Event";

/// One header line, as either side sends it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Header {
    Connect {
        ticket: String,
        name: String,
    },
    Connected,
    Subscribe(String),
    /// An event follows: exactly `length` bytes of JSON.
    Event {
        name: String,
        length: usize,
    },
    Close,
}

/// What is wrong with a header line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HeaderError {
    #[error("an unknown broker line: {0:?}")]
    Unknown(String),
    #[error("a malformed {0} line: {1:?}")]
    Malformed(&'static str, String),
    #[error("an event of {0} bytes (at most {MAX_EVENT_BYTES} are read)")]
    TooLong(usize),
}

impl Header {
    /// Reads one header line (without its `\n`; a `\r` before it is dropped).
    pub fn parse(line: &str) -> Result<Self, HeaderError> {
        let line = line.strip_suffix('\r').unwrap_or(line);
        let excerpt = || crate::files::excerpt(line, 80);
        if let Some(rest) = line.strip_prefix("EVENT ") {
            let mut cols = rest.split_whitespace();
            let (Some(name), Some(length), None) = (cols.next(), cols.next(), cols.next()) else {
                return Err(HeaderError::Malformed("EVENT", excerpt()));
            };
            let length: usize = length
                .parse()
                .map_err(|_| HeaderError::Malformed("EVENT", excerpt()))?;
            if length > MAX_EVENT_BYTES {
                return Err(HeaderError::TooLong(length));
            }
            return Ok(Header::Event {
                name: name.to_string(),
                length,
            });
        }
        if line == "SUBSCRIBE" || line.starts_with("SUBSCRIBE ") {
            return Ok(Header::Subscribe(line[9..].trim().to_string()));
        }
        if line.starts_with("CONNECTED") {
            return Ok(Header::Connected);
        }
        if let Some(rest) = line.strip_prefix("CONNECT ") {
            let mut cols = rest.split_whitespace();
            return match (cols.next(), cols.next(), cols.next()) {
                (Some(ticket), Some(name), None) => Ok(Header::Connect {
                    ticket: ticket.to_string(),
                    name: name.to_string(),
                }),
                _ => Err(HeaderError::Malformed("CONNECT", excerpt())),
            };
        }
        if line.starts_with("CLOSE") {
            return Ok(Header::Close);
        }
        Err(HeaderError::Unknown(excerpt()))
    }

    /// The line as sent, with its `\n`.
    pub fn line(&self) -> String {
        match self {
            Header::Connect { ticket, name } => {
                format!("CONNECT {} {}\n", no_spaces(ticket), no_spaces(name))
            }
            Header::Connected => "CONNECTED\n".into(),
            Header::Subscribe(filter) => format!("SUBSCRIBE {filter}\n"),
            Header::Event { name, length } => format!("EVENT {name} {length}\n"),
            Header::Close => "CLOSE\n".into(),
        }
    }
}

/// Tickets and names are one word on the wire (IrisTK replaces spaces by underscores).
fn no_spaces(s: &str) -> String {
    s.replace(char::is_whitespace, "_")
}

/// An event on the wire: its header line and its JSON body.
pub fn event_bytes(name: &str, json: &Value) -> Vec<u8> {
    let body = json.to_string();
    let mut out = Header::Event {
        name: name.to_string(),
        length: body.len(),
    }
    .line()
    .into_bytes();
    out.extend_from_slice(body.as_bytes());
    out
}

/// A filter of event names, as IrisTK reads one: items joined by `;` accept a name when any item does; an item
/// is patterns separated by spaces, the last that matches deciding (`!` before a pattern excludes); `*` is any
/// run of characters but `.`, `**` any run at all. The empty filter accepts nothing.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NameFilter {
    items: Vec<Vec<NamePattern>>,
}

/// One pattern of a filter's item: what it matches, and whether a match includes or (`!`) excludes.
#[derive(Debug, Clone, PartialEq, Eq)]
struct NamePattern {
    include: bool,
    pattern: String,
}

impl NameFilter {
    pub fn parse(text: &str) -> Self {
        let items = text
            .split(';')
            .map(|item| {
                item.split_whitespace()
                    .map(|p| match p.strip_prefix('!') {
                        Some(rest) => NamePattern {
                            include: false,
                            pattern: rest.to_string(),
                        },
                        None => NamePattern {
                            include: true,
                            pattern: p.to_string(),
                        },
                    })
                    .collect::<Vec<_>>()
            })
            .filter(|item| !item.is_empty())
            .collect();
        Self { items }
    }

    /// Accepts every name.
    pub fn all() -> Self {
        Self::parse("**")
    }

    pub fn accepts(&self, name: &str) -> bool {
        self.items.iter().any(|item| {
            // an item of exclusions only accepts what none of them matches
            let mut accepted = item.iter().all(|p| !p.include);
            for p in item {
                if matches(p.pattern.as_bytes(), name.as_bytes()) {
                    accepted = p.include;
                }
            }
            accepted
        })
    }

    /// Both filters' items: what either accepts.
    pub fn union(&self, other: &NameFilter) -> Self {
        let mut items = self.items.clone();
        items.extend(other.items.iter().cloned());
        Self { items }
    }
}

impl std::fmt::Display for NameFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, item) in self.items.iter().enumerate() {
            if i > 0 {
                f.write_str(";")?;
            }
            for (j, p) in item.iter().enumerate() {
                if j > 0 {
                    f.write_str(" ")?;
                }
                if !p.include {
                    f.write_str("!")?;
                }
                f.write_str(&p.pattern)?;
            }
        }
        Ok(())
    }
}

/// Whether `name` matches `pattern` whole (`*` within a dot-separated part, `**` across parts). Decided
/// token by token from the pattern's end, keeping for each position of the name whether the rest of the
/// pattern matches from there: a pattern of many stars, as a hostile broker may send, costs the pattern's
/// length times the name's, never the number of ways to cut the name into pieces.
fn matches(pattern: &[u8], name: &[u8]) -> bool {
    if !pattern.contains(&b'*') {
        return pattern == name;
    }
    // after[j]: the pattern's tokens after the current one match name[j..]; here[j]: from the current one
    let n = name.len();
    let mut after = vec![false; n + 1];
    after[n] = true;
    let mut here = vec![false; n + 1];
    let mut tokens = Vec::new();
    let mut rest = pattern;
    while let Some((&c, more)) = rest.split_first() {
        match (c, more.first()) {
            (b'*', Some(b'*')) => {
                tokens.push(Token::AnyRun);
                rest = &more[1..];
            }
            (b'*', _) => {
                tokens.push(Token::PartRun);
                rest = more;
            }
            _ => {
                tokens.push(Token::Byte(c));
                rest = more;
            }
        }
    }
    for token in tokens.iter().rev() {
        for j in (0..=n).rev() {
            here[j] = match token {
                Token::Byte(c) => name.get(j) == Some(c) && after[j + 1],
                Token::AnyRun => after[j] || (j < n && here[j + 1]),
                Token::PartRun => after[j] || (j < n && name[j] != b'.' && here[j + 1]),
            };
        }
        std::mem::swap(&mut after, &mut here);
    }
    after[0]
}

/// One piece of a name pattern.
#[derive(Debug, Clone, Copy)]
enum Token {
    Byte(u8),
    /// `**`: any run of bytes.
    AnyRun,
    /// `*`: any run of bytes without a `.`.
    PartRun,
}

/// An event's JSON: the class, the name, the sender, an id and a time, then the parameters.
pub fn event_json(
    name: &str,
    sender: &str,
    id: &str,
    time: &str,
    params: Map<String, Value>,
) -> Value {
    let mut obj = Map::new();
    obj.insert("class".into(), EVENT_CLASS.into());
    obj.insert("event_name".into(), name.into());
    obj.insert("event_sender".into(), sender.into());
    obj.insert("event_id".into(), id.into());
    obj.insert("event_time".into(), time.into());
    for (k, v) in params {
        obj.entry(k).or_insert(v);
    }
    Value::Object(obj)
}

/// What is wrong with an event's body.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BodyError {
    #[error("the body of {name} is not JSON: {why}")]
    NotJson { name: String, why: String },
    #[error("the body of {0} is not a JSON object")]
    NotAnObject(String),
    #[error("{0} has no \"class\" (IrisTK's modules drop such an event)")]
    NoClass(String),
}

impl BodyError {
    /// Which fault this is, to report each kind once.
    pub fn kind(&self) -> &'static str {
        match self {
            BodyError::NotJson { .. } => "not JSON",
            BodyError::NotAnObject(_) => "not an object",
            BodyError::NoClass(_) => "no class",
        }
    }
}

/// Reads an event's body: a JSON object with a `class` (a trailing newline, as the broker relays it, is fine).
pub fn parse_event_body(name: &str, bytes: &[u8]) -> Result<Map<String, Value>, BodyError> {
    let value: Value = serde_json::from_slice(bytes).map_err(|e| BodyError::NotJson {
        name: name.to_string(),
        why: crate::files::excerpt(&e.to_string(), 120),
    })?;
    let Value::Object(obj) = value else {
        return Err(BodyError::NotAnObject(name.to_string()));
    };
    if !obj.contains_key("class") {
        return Err(BodyError::NoClass(name.to_string()));
    }
    Ok(obj)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_lines_read_and_written() {
        for h in [
            Header::Connect {
                ticket: "kaspar".into(),
                name: "teach".into(),
            },
            Header::Connected,
            Header::Subscribe("sense.button;action.kaspar.**".into()),
            Header::Event {
                name: "sense.button".into(),
                length: 42,
            },
            Header::Close,
        ] {
            let line = h.line();
            assert!(line.ends_with('\n'));
            assert_eq!(Header::parse(line.trim_end_matches('\n')), Ok(h));
        }
        assert_eq!(
            Header::Connect {
                ticket: "a b".into(),
                name: "my module".into()
            }
            .line(),
            "CONNECT a_b my_module\n"
        );
        assert_eq!(
            Header::parse("SUBSCRIBE"),
            Ok(Header::Subscribe(String::new()))
        );
        assert_eq!(
            Header::parse("EVENT sense.button 12\r"),
            Ok(Header::Event {
                name: "sense.button".into(),
                length: 12
            })
        );
        assert!(matches!(
            Header::parse("EVENT sense.button"),
            Err(HeaderError::Malformed("EVENT", _))
        ));
        assert!(matches!(
            Header::parse("EVENT x -3"),
            Err(HeaderError::Malformed(..))
        ));
        assert_eq!(
            Header::parse("EVENT x 99999999999"),
            Err(HeaderError::TooLong(99_999_999_999))
        );
        assert!(matches!(
            Header::parse("HELLO"),
            Err(HeaderError::Unknown(_))
        ));
    }

    #[test]
    fn filters_follow_iristk_wildcards() {
        let f = NameFilter::parse("sense.button;action.kaspar.*");
        assert!(f.accepts("sense.button"));
        assert!(f.accepts("action.kaspar.stop"));
        assert!(!f.accepts("action.kaspar.stop.now"));
        assert!(!f.accepts("sense.buttons"));
        assert!(!f.accepts("action.speech"));
        let all = NameFilter::parse("**");
        assert!(all.accepts("monitor.kaspar.decision") && all.accepts(""));
        let some = NameFilter::parse("monitor.** !monitor.kaspar.awaiting");
        assert!(some.accepts("monitor.kaspar.trial"));
        assert!(!some.accepts("monitor.kaspar.awaiting"));
        assert!(!some.accepts("action.speech"));
        let not = NameFilter::parse("!action.*");
        assert!(not.accepts("sense.button") && !not.accepts("action.speech"));
        let none = NameFilter::parse("");
        assert!(!none.accepts("sense.button"));
        assert_eq!(none, NameFilter::default());
        let both = NameFilter::parse("sense.*").union(&NameFilter::parse("action.speech"));
        assert!(both.accepts("sense.button") && both.accepts("action.speech"));
        assert_eq!(both.to_string(), "sense.*;action.speech");
        assert_eq!(some.to_string(), "monitor.** !monitor.kaspar.awaiting");
    }

    /// The matcher decides as the plain recursive reading of the wildcards does, on every pattern of up to
    /// six bytes of `a`, `.` and `*` and every name of up to five of `a`, `b` and `.`.
    #[test]
    fn the_matcher_is_the_recursive_reading_of_the_wildcards() {
        fn recursive(pattern: &[u8], name: &[u8]) -> bool {
            match pattern {
                [] => name.is_empty(),
                [b'*', b'*', rest @ ..] => (0..=name.len()).any(|i| recursive(rest, &name[i..])),
                [b'*', rest @ ..] => {
                    let part = name.iter().position(|&c| c == b'.').unwrap_or(name.len());
                    (0..=part).any(|i| recursive(rest, &name[i..]))
                }
                [c, rest @ ..] => name.first() == Some(c) && recursive(rest, &name[1..]),
            }
        }
        fn all(alphabet: &[u8], longest: u32) -> Vec<Vec<u8>> {
            let mut out = vec![Vec::new()];
            for len in 1..=longest {
                for k in 0..alphabet.len().pow(len) {
                    let mut word = Vec::new();
                    let mut rest = k;
                    for _ in 0..len {
                        word.push(alphabet[rest % alphabet.len()]);
                        rest /= alphabet.len();
                    }
                    out.push(word);
                }
            }
            out
        }
        let names = all(b"ab.", 5);
        let mut accepted = 0;
        for pattern in all(b"a.*", 6) {
            for name in &names {
                let m = matches(&pattern, name);
                assert_eq!(m, recursive(&pattern, name), "{pattern:?} {name:?}");
                accepted += m as u32;
            }
        }
        assert!(accepted > 10_000, "{accepted}");
    }

    #[test]
    fn events_carry_their_class_and_read_back() {
        let mut params = Map::new();
        params.insert("text".into(), "Is this the Kürbis?".into());
        let json = event_json(
            "action.speech",
            "kaspar-teach",
            "kaspar-teach.1.0",
            "2026-12-15 10:00:00.000",
            params,
        );
        let bytes = event_bytes("action.speech", &json);
        let text = String::from_utf8(bytes.clone()).unwrap();
        let (header, body) = text.split_once('\n').unwrap();
        let Header::Event { name, length } = Header::parse(header).unwrap() else {
            panic!("{header}")
        };
        assert_eq!(name, "action.speech");
        assert_eq!(
            length,
            body.len(),
            "the length counts bytes, not characters"
        );
        let mut relayed = body.as_bytes().to_vec();
        relayed.push(b'\n');
        let obj = parse_event_body(&name, &relayed).unwrap();
        assert_eq!(obj["class"], EVENT_CLASS);
        assert_eq!(obj["event_name"], "action.speech");
        assert_eq!(obj["text"], "Is this the Kürbis?");
        assert!(matches!(
            parse_event_body("x", b"{\"event_name\":\"x\"}"),
            Err(BodyError::NoClass(_))
        ));
        assert!(matches!(
            parse_event_body("x", b"[1]"),
            Err(BodyError::NotAnObject(_))
        ));
        assert!(matches!(
            parse_event_body("x", b"{\"class\":"),
            Err(BodyError::NotJson { .. })
        ));
    }
}
