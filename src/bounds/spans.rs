//! Where a value sits in a RON file. A light reading of the text's structure (structs, tuples, lists, maps and
//! the places of the values in them) turns a field's path into a line and column, for a value the checks
//! refused after ron read the file, and a line and column into a field's path, for a number ron itself
//! refused (its message says where, not for which field). It reads what ron reads and gives up on anything
//! else: it is only asked about files ron has already read or refused, and it never panics.

use std::fmt;

use super::reader::{Kind, Node, is_number_byte, read};

/// One step of a path into a RON value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    /// A struct's field.
    Field(String),
    /// A list's or a tuple's element.
    Index(usize),
    /// A map's value, by its key (a string key without its quotes).
    Key(String),
}

/// The path of a value in a file: `joints[4].speed_limit_deg_s`, `poses["rest"]["TORSO"]`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FieldPath(pub Vec<Seg>);

impl FieldPath {
    pub fn root() -> Self {
        Self::default()
    }

    pub fn field(mut self, name: &str) -> Self {
        self.0.push(Seg::Field(name.into()));
        self
    }

    pub fn index(mut self, i: usize) -> Self {
        self.0.push(Seg::Index(i));
        self
    }

    pub fn key(mut self, key: &str) -> Self {
        self.0.push(Seg::Key(key.into()));
        self
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Field(name) if i == 0 => f.write_str(name)?,
                Seg::Field(name) => write!(f, ".{name}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
                Seg::Key(k) => write!(f, "[{k:?}]")?,
            }
        }
        Ok(())
    }
}

/// A line and a column, both from 1, the column in characters (as ron counts them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineCol {
    pub line: usize,
    pub col: usize,
}

/// Where in its file an error is, said after the file's name: `:12:18` for a value the checks refused, `,
/// field joints[3].id` for a number ron refused (ron's own message gives the line and column), or nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum Place {
    #[default]
    Unknown,
    At(LineCol),
    Field(FieldPath),
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Place::Unknown => Ok(()),
            Place::At(p) => write!(f, ":{}:{}", p.line, p.col),
            Place::Field(path) => write!(f, ", field {path}"),
        }
    }
}

/// The place of a value the checks refused: its line and column, when the file gives the value (a field
/// left out has its default and no place).
pub fn value_place(text: &str, path: Option<&FieldPath>) -> Place {
    match path.and_then(|p| locate(text, p)) {
        Some(at) => Place::At(at),
        None => Place::Unknown,
    }
}

/// The place of an error ron gave: for a number ron refused (not an integer, out of the type's range, a
/// float where an integer goes), the field it was given for; for anything else nothing, since ron's message
/// says what is wrong where.
pub fn syntax_place(text: &str, e: &ron::error::SpannedError) -> Place {
    use ron::Error as E;
    let numeric = match &e.code {
        E::ExpectedInteger
        | E::IntegerOutOfBounds
        | E::InvalidIntegerDigit { .. }
        | E::ExpectedFloat
        | E::FloatUnderscore
        | E::UnderscoreAtBeginning => true,
        // `-0.0` where an integer goes: ron reads `-0` and then expects a comma at the point
        E::ExpectedComma => at_number(text, e.span.start.line, e.span.start.col),
        _ => false,
    };
    let at = LineCol {
        line: e.span.start.line,
        col: e.span.start.col,
    };
    match numeric.then(|| field_at(text, at)).flatten() {
        Some(path) if !path.0.is_empty() => Place::Field(path),
        _ => Place::Unknown,
    }
}

/// The line and column of the value at `path`.
pub fn locate(text: &str, path: &FieldPath) -> Option<LineCol> {
    let root = read(text)?;
    let mut node = &root;
    for seg in &path.0 {
        node = match (seg, &node.kind) {
            (Seg::Field(name), Kind::Fields(fields)) => {
                &fields.iter().rev().find(|(n, _, _)| n == name)?.2
            }
            (Seg::Index(i), Kind::Items(items)) => &items.get(*i)?.1,
            (Seg::Key(k), Kind::Entries(entries)) => {
                &entries.iter().rev().find(|(key, _, _)| key == k)?.2
            }
            _ => return None,
        };
    }
    Some(line_col(text, node.start))
}

/// The path of the innermost value at `at` (a value's place runs from the colon or comma before it to its
/// end).
pub fn field_at(text: &str, at: LineCol) -> Option<FieldPath> {
    let offset = offset_of(text, at)?;
    let root = read(text)?;
    let mut path = FieldPath::root();
    let mut node = &root;
    'down: loop {
        let inside = |from: usize, n: &Node| from <= offset && offset <= n.end;
        match &node.kind {
            Kind::Atom => break,
            Kind::Fields(fields) => {
                for (name, from, n) in fields {
                    if inside(*from, n) {
                        path.0.push(Seg::Field(name.clone()));
                        node = n;
                        continue 'down;
                    }
                }
            }
            Kind::Items(items) => {
                for (i, (from, n)) in items.iter().enumerate() {
                    if inside(*from, n) {
                        path.0.push(Seg::Index(i));
                        node = n;
                        continue 'down;
                    }
                }
            }
            Kind::Entries(entries) => {
                for (key, from, n) in entries {
                    if inside(*from, n) {
                        path.0.push(Seg::Key(key.clone()));
                        node = n;
                        continue 'down;
                    }
                }
            }
        }
        break;
    }
    Some(path)
}

/// Whether the character at `line`:`col` is within a number.
fn at_number(text: &str, line: usize, col: usize) -> bool {
    let Some(offset) = offset_of(text, LineCol { line, col }) else {
        return false;
    };
    let b = text.as_bytes();
    if !b.get(offset).is_some_and(|&c| is_number_byte(c)) {
        return false;
    }
    let mut start = offset;
    while start > 0 && is_number_byte(b[start - 1]) {
        start -= 1;
    }
    b[start].is_ascii_digit() || matches!(b[start], b'-' | b'+' | b'.')
}

/// The byte offset of a line and column (the end of the text for a place just after it).
fn offset_of(text: &str, at: LineCol) -> Option<usize> {
    let (mut line, mut col) = (1, 1);
    for (i, c) in text.char_indices() {
        if line == at.line && col == at.col {
            return Some(i);
        }
        if c == '\n' {
            line += 1;
            col = 1;
        } else {
            col += 1;
        }
    }
    (line == at.line && col == at.col).then_some(text.len())
}

fn line_col(text: &str, offset: usize) -> LineCol {
    let before = text.get(..offset).unwrap_or(text);
    LineCol {
        line: 1 + before.matches('\n').count(),
        col: 1 + before.chars().rev().take_while(|&c| c != '\n').count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"// a comment (with: brackets [
Body(
    name: "K", /* a /* nested */ comment */
    joints: [
        (name: "A", id: 1, speed: 2.5),
        (name: "B", id: 2,
            speed: NaN),
    ],
    poses: {"rest": {"A": 0.0, "B": -1e-320}},
    pair: (1.0, 3.0),
    mouth: Some("A"),
)"#;

    #[test]
    fn a_path_is_found_at_its_line_and_column() {
        let at = |p: FieldPath| locate(TEXT, &p).map(|l| (l.line, l.col));
        let joint = |i| FieldPath::root().field("joints").index(i);
        assert_eq!(at(joint(0).field("speed")), Some((5, 35)));
        assert_eq!(at(joint(1).field("speed")), Some((7, 20)));
        assert_eq!(
            at(FieldPath::root().field("poses").key("rest").key("B")),
            Some((9, 37))
        );
        assert_eq!(at(FieldPath::root().field("pair").index(1)), Some((10, 17)));
        assert_eq!(at(FieldPath::root().field("name")), Some((3, 11)));
        assert_eq!(at(FieldPath::root().field("nothing")), None);
        assert_eq!(at(joint(5)), None);
    }

    #[test]
    fn a_line_and_column_is_found_in_its_field() {
        let path = |line, col| field_at(TEXT, LineCol { line, col }).map(|p| p.to_string());
        // the space before the value counts as the value's place, as ron points there
        assert_eq!(path(5, 24).as_deref(), Some("joints[0].id"));
        assert_eq!(path(5, 25).as_deref(), Some("joints[0].id"));
        assert_eq!(path(9, 39).as_deref(), Some(r#"poses["rest"]["B"]"#));
        assert_eq!(path(10, 16).as_deref(), Some("pair[1]"));
        assert_eq!(path(1, 3).as_deref(), Some(""));
    }

    #[test]
    fn ron_s_number_errors_name_their_field() {
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct S {
            id: u8,
            n: u32,
            v: Vec<u8>,
        }
        for (v, field) in [
            ("1e-320", "id"),
            ("1e308", "id"),
            ("18446744073709551616", "id"),
            ("-0.0", "id"),
            ("NaN", "id"),
            ("inf", "id"),
            ("300", "id"),
        ] {
            let text = format!("(\n  id: {v},\n  n: 1,\n  v: [],\n)");
            let e = ron::from_str::<S>(&text).unwrap_err();
            assert_eq!(
                syntax_place(&text, &e).to_string(),
                format!(", field {field}"),
                "{v}: {e}"
            );
        }
        // not a number's error: ron's message says it all
        let text = "(id: 1, n: 1, v: 3)";
        let e = ron::from_str::<S>(text).unwrap_err();
        assert_eq!(syntax_place(text, &e), Place::Unknown);
    }

    #[test]
    fn any_text_is_read_without_a_panic() {
        for text in [
            "",
            "(",
            "(a:",
            "[1,",
            "{\"k\": ",
            "r#\"",
            "'",
            "/* open",
            "#![enable(",
            "(a: 1, b: [2, 3], c: {4: 5}) trailing",
            "ü(ß: 1)",
        ] {
            let _ = locate(text, &FieldPath::root().field("a"));
            for line in 0..3 {
                for col in 0..12 {
                    let _ = field_at(text, LineCol { line, col });
                }
            }
        }
        let deep = "[".repeat(10_000);
        assert!(locate(&deep, &FieldPath::root().index(0)).is_none());
    }
}
