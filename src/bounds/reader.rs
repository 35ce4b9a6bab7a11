//! A light reading of a RON text's structure for [`super::spans`]: each value's place (byte offsets) and, for
//! structs, tuples, lists and maps, the values in them with the places they stand in. It reads the RON the
//! project's files are written in and gives up (None) on anything else; it never panics, and it stops at a
//! nesting deeper than ron's own limit.

/// A value read lightly: where it starts and ends (byte offsets, the end included) and what is in it.
pub(super) struct Node {
    pub start: usize,
    pub end: usize,
    pub kind: Kind,
}

pub(super) enum Kind {
    /// A number, a string, a name.
    Atom,
    /// A struct's fields: name, where its place starts (after the colon), value.
    Fields(Vec<(String, usize, Node)>),
    /// A list's or tuple's elements: where each place starts (after the bracket or comma), value.
    Items(Vec<(usize, Node)>),
    /// A map's entries: the key (a string key without its quotes), where its value's place starts, value.
    Entries(Vec<(String, usize, Node)>),
}

/// Nesting deeper than this is not read (ron's own default limit is 128).
const MAX_DEPTH: usize = 128;

pub(super) fn read(text: &str) -> Option<Node> {
    let mut r = Reader {
        s: text.as_bytes(),
        i: 0,
        depth: 0,
    };
    r.skip();
    // inner attributes: #![enable(implicit_some)]
    while r.peek() == Some(b'#') {
        while r.peek()? != b']' {
            r.i += 1;
        }
        r.i += 1;
        r.skip();
    }
    r.value()
}

struct Reader<'a> {
    s: &'a [u8],
    i: usize,
    depth: usize,
}

impl Reader<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn at(&self, k: usize) -> Option<u8> {
        self.s.get(self.i + k).copied()
    }

    /// Skips white space and comments (block comments nest, as in ron).
    fn skip(&mut self) {
        loop {
            match (self.peek(), self.at(1)) {
                (Some(c), _) if c.is_ascii_whitespace() => self.i += 1,
                (Some(b'/'), Some(b'/')) => {
                    while self.peek().is_some_and(|c| c != b'\n') {
                        self.i += 1;
                    }
                }
                (Some(b'/'), Some(b'*')) => {
                    let mut depth = 0usize;
                    while self.i < self.s.len() {
                        match (self.peek(), self.at(1)) {
                            (Some(b'/'), Some(b'*')) => {
                                depth += 1;
                                self.i += 2;
                            }
                            (Some(b'*'), Some(b'/')) => {
                                depth -= 1;
                                self.i += 2;
                                if depth == 0 {
                                    break;
                                }
                            }
                            _ => self.i += 1,
                        }
                    }
                }
                _ => return,
            }
        }
    }

    fn expect(&mut self, c: u8) -> Option<()> {
        self.skip();
        (self.peek()? == c).then(|| self.i += 1)
    }

    fn value(&mut self) -> Option<Node> {
        self.skip();
        if self.depth >= MAX_DEPTH {
            return None;
        }
        self.depth += 1;
        let node = self.value_here();
        self.depth -= 1;
        node
    }

    fn value_here(&mut self) -> Option<Node> {
        let start = self.i;
        let c = self.peek()?;
        let atom = |r: &Self| {
            Some(Node {
                start,
                end: r.i.saturating_sub(1),
                kind: Kind::Atom,
            })
        };
        match c {
            b'(' => self.paren(start),
            b'[' => {
                self.i += 1;
                let items = self.items(b']')?;
                Some(Node {
                    start,
                    end: self.i - 1,
                    kind: Kind::Items(items),
                })
            }
            b'{' => self.map(start),
            b'"' => {
                self.string()?;
                atom(self)
            }
            b'\'' => {
                self.char_literal()?;
                atom(self)
            }
            b'b' if matches!(self.at(1), Some(b'"' | b'\'')) => {
                self.i += 1;
                if self.peek()? == b'"' {
                    self.string()?;
                } else {
                    self.char_literal()?;
                }
                atom(self)
            }
            b'r' if self.raw_string_ahead() => {
                self.raw_string()?;
                atom(self)
            }
            c if c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.') => {
                while self.peek().is_some_and(is_number_byte) {
                    self.i += 1;
                }
                atom(self)
            }
            c if is_ident_start(c) => {
                self.ident()?;
                let after = self.i;
                self.skip();
                if self.peek() == Some(b'(') {
                    // a named struct, an enum's variant, Some(..)
                    self.paren(start)
                } else {
                    self.i = after;
                    atom(self)
                }
            }
            _ => None,
        }
    }

    /// A struct's fields or a tuple's elements, from the opening parenthesis.
    fn paren(&mut self, start: usize) -> Option<Node> {
        self.i += 1;
        self.skip();
        let kind = if self.field_ahead() {
            let mut fields = Vec::new();
            loop {
                self.skip();
                if self.peek()? == b')' {
                    break;
                }
                let name = self.ident()?;
                self.expect(b':')?;
                let from = self.i;
                let v = self.value()?;
                fields.push((name, from, v));
                self.skip();
                match self.peek()? {
                    b',' => self.i += 1,
                    b')' => break,
                    _ => return None,
                }
            }
            self.i += 1;
            Kind::Fields(fields)
        } else {
            Kind::Items(self.items(b')')?)
        };
        Some(Node {
            start,
            end: self.i - 1,
            kind,
        })
    }

    /// Elements up to `close`, the opening bracket read.
    fn items(&mut self, close: u8) -> Option<Vec<(usize, Node)>> {
        let mut items = Vec::new();
        let mut from = self.i;
        loop {
            self.skip();
            if self.peek()? == close {
                break;
            }
            let v = self.value()?;
            items.push((from, v));
            self.skip();
            match self.peek()? {
                b',' => {
                    self.i += 1;
                    from = self.i;
                }
                c if c == close => break,
                _ => return None,
            }
        }
        self.i += 1;
        Some(items)
    }

    fn map(&mut self, start: usize) -> Option<Node> {
        self.i += 1;
        let mut entries = Vec::new();
        loop {
            self.skip();
            if self.peek()? == b'}' {
                break;
            }
            let key_start = self.i;
            let key = self.value()?;
            let raw = std::str::from_utf8(self.s.get(key_start..=key.end)?).ok()?;
            let key = match raw.strip_prefix('"').and_then(|k| k.strip_suffix('"')) {
                Some(k) => k.to_string(),
                None => raw.to_string(),
            };
            self.expect(b':')?;
            let from = self.i;
            let v = self.value()?;
            entries.push((key, from, v));
            self.skip();
            match self.peek()? {
                b',' => self.i += 1,
                b'}' => break,
                _ => return None,
            }
        }
        self.i += 1;
        Some(Node {
            start,
            end: self.i - 1,
            kind: Kind::Entries(entries),
        })
    }

    /// Whether a struct's field comes next (`name:`), not a tuple's element.
    fn field_ahead(&mut self) -> bool {
        let here = self.i;
        let field = self.peek().is_some_and(is_ident_start) && self.ident().is_some() && {
            self.skip();
            self.peek() == Some(b':')
        };
        self.i = here;
        field
    }

    fn ident(&mut self) -> Option<String> {
        let start = self.i;
        // a raw identifier (r#name) may also hold + - .
        let raw = self.peek() == Some(b'r') && self.at(1) == Some(b'#');
        if raw {
            self.i += 2;
        }
        if !self.peek().is_some_and(is_ident_start) {
            self.i = start;
            return None;
        }
        while self.peek().is_some_and(|c| {
            is_ident_start(c) || c.is_ascii_digit() || (raw && matches!(c, b'+' | b'-' | b'.'))
        }) {
            self.i += 1;
        }
        let raw = std::str::from_utf8(&self.s[start..self.i]).ok()?;
        Some(raw.strip_prefix("r#").unwrap_or(raw).to_string())
    }

    fn string(&mut self) -> Option<()> {
        self.i += 1;
        loop {
            match self.peek()? {
                b'\\' => self.i += 2,
                b'"' => {
                    self.i += 1;
                    return Some(());
                }
                _ => self.i += 1,
            }
        }
    }

    fn char_literal(&mut self) -> Option<()> {
        self.i += 1;
        loop {
            match self.peek()? {
                b'\\' => self.i += 2,
                b'\'' => {
                    self.i += 1;
                    return Some(());
                }
                _ => self.i += 1,
            }
        }
    }

    fn raw_string_ahead(&self) -> bool {
        let mut k = 1;
        while self.at(k) == Some(b'#') {
            k += 1;
        }
        self.at(k) == Some(b'"')
    }

    fn raw_string(&mut self) -> Option<()> {
        self.i += 1;
        let mut hashes = 0;
        while self.peek()? == b'#' {
            hashes += 1;
            self.i += 1;
        }
        self.i += 1;
        loop {
            if self.peek()? == b'"' && (1..=hashes).all(|k| self.at(k) == Some(b'#')) {
                self.i += 1 + hashes;
                return Some(());
            }
            self.i += 1;
        }
    }
}

fn is_ident_start(c: u8) -> bool {
    c.is_ascii_alphabetic() || c == b'_' || c >= 0x80
}

/// Whether `c` may be part of a number (digits, signs, exponents, `inf`, `NaN`, `0x..`, `_`).
pub(super) fn is_number_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.' | b'+' | b'-')
}
