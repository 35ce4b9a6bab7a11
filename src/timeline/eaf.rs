//! A session as an ELAN document (EAF 3.0): the tiers of the tab-delimited export, each annotation on two
//! time slots in milliseconds, and the session's video linked (`MEDIA_DESCRIPTOR` with the file's URL and
//! its path relative to the document, both percent-encoded, its MIME type and `TIME_ORIGIN`), so that ELAN
//! opens the video with the annotations where they happened. A video that started before the session is
//! linked with the session's start as its time origin and the annotations on the session's clock; one that
//! started after it (the program's own camera always does) with the annotations on the video's clock, since
//! ELAN's origin is a point in the media and cannot be negative. Written with quick-xml, which
//! escapes what XML must; characters XML 1.0 cannot hold are written as spaces.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

use super::export::{Annotation, ExportError};

/// The linguistic type every tier of the document uses.
pub const LINGUISTIC_TYPE: &str = "kaspar-teach";

/// The media an ELAN document links, as its descriptor gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct MediaDescriptor {
    /// `file:` URL of the media's absolute path, percent-encoded.
    pub url: String,
    /// The media's path relative to the document's folder (`./x.mkv`), percent-encoded, when it can be given.
    pub relative: Option<String>,
    pub mime: &'static str,
    /// Milliseconds into the media at which the document's time zero is (never negative: ELAN's origin is a
    /// point in the media).
    pub time_origin_ms: u64,
    /// The document's clock: the session's, or the media's.
    pub clock: DocumentClock,
}

/// Which clock a document's times are on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DocumentClock {
    /// The session's: the media started first and runs at the session's pace, and the session's start is at
    /// the descriptor's time origin in it.
    Session,
    /// The media's: it started after the session (which ELAN's origin cannot say), or runs at another pace.
    /// A session time `t` (µs) is media time `(t - session_us_at_media_zero) / speed`; what comes before the
    /// media's start is put at its start.
    Media {
        session_us_at_media_zero: f64,
        speed: f64,
    },
}

impl DocumentClock {
    /// The document's time (µs) of session time `t_us`, and whether it was before the media's start.
    pub fn at(self, t_us: u64) -> (u64, bool) {
        match self {
            Self::Session => (t_us, false),
            Self::Media {
                session_us_at_media_zero,
                speed,
            } => {
                #[allow(clippy::cast_precision_loss)]
                let media = (t_us as f64 - session_us_at_media_zero) / speed;
                if media.is_finite() && media >= 0.0 {
                    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                    let us = media.round() as u64;
                    (us, false)
                } else {
                    (0, true)
                }
            }
        }
    }
}

/// The characters a path keeps as they are in a `file:` URL (RFC 3986's unreserved ones and the separator);
/// every other byte, a space, `#`, `%` and `?` among them, is percent-encoded.
const URL_PATH: &percent_encoding::AsciiSet = &percent_encoding::NON_ALPHANUMERIC
    .remove(b'-')
    .remove(b'.')
    .remove(b'_')
    .remove(b'~')
    .remove(b'/');

/// A path as a URL's path, percent-encoded byte by byte.
pub fn url_path(path: &str) -> String {
    percent_encoding::utf8_percent_encode(path, URL_PATH).to_string()
}

impl MediaDescriptor {
    /// The descriptor of a recording's video (`map`, from its media side file or its own camera), for a
    /// document written into `out_dir`.
    pub fn of(map: &super::media::VideoMap, out_dir: &Path) -> Self {
        let media = &map.path;
        let absolute = std::fs::canonicalize(media).unwrap_or_else(|_| {
            std::env::current_dir()
                .map(|d| d.join(media))
                .unwrap_or(media.clone())
        });
        let relative = real_folder(out_dir)
            .and_then(|d| relative_path(&d, &absolute))
            .map(|r| url_path(&r));
        #[allow(clippy::float_cmp)]
        let (time_origin_ms, clock) = if map.speed == 1.0 && map.session_us_at_media_zero <= 0.0 {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let origin = (-map.session_us_at_media_zero / 1000.0).round() as u64;
            (origin, DocumentClock::Session)
        } else {
            (
                0,
                DocumentClock::Media {
                    session_us_at_media_zero: map.session_us_at_media_zero,
                    speed: map.speed,
                },
            )
        };
        Self {
            url: format!("file://{}", url_path(&absolute.to_string_lossy())),
            relative,
            mime: super::media::mime_type(media),
            time_origin_ms,
            clock,
        }
    }
}

/// Where a folder is, also one still to be made: its nearest existing ancestor's real path and the rest.
fn real_folder(dir: &Path) -> Option<std::path::PathBuf> {
    let mut rest = Vec::new();
    let mut at = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    loop {
        if let Ok(real) = std::fs::canonicalize(at) {
            return Some(rest.iter().rev().fold(real, |p, c| p.join(c)));
        }
        rest.push(at.file_name()?.to_os_string());
        at = at
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
    }
}

/// `to` relative to the folder `from` (`./x.mkv`, `../video/x.mkv`), both absolute.
fn relative_path(from: &Path, to: &Path) -> Option<String> {
    let from: Vec<_> = from.components().collect();
    let to_parts: Vec<_> = to.components().collect();
    let common = from
        .iter()
        .zip(&to_parts)
        .take_while(|(a, b)| a == b)
        .count();
    if common == 0 {
        return None;
    }
    let mut parts: Vec<String> = vec![".".into()];
    parts.extend(std::iter::repeat_n("..".to_string(), from.len() - common));
    parts.extend(
        to_parts[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    Some(parts.join("/"))
}

/// The text as the tab-delimited export gives it and XML 1.0 can hold it: control characters (tabs and line
/// breaks among them) become spaces.
fn xml_text(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() || c == '\u{FFFE}' || c == '\u{FFFF}' {
                ' '
            } else {
                c
            }
        })
        .collect()
}

/// Milliseconds of a time in microseconds, as the tab-delimited export rounds them.
fn ms(us: u64) -> u64 {
    (us + 500) / 1000
}

/// The document's HEADER: the media descriptor and the last annotation id used.
fn header<W: Write>(
    w: &mut Writer<W>,
    media: Option<&MediaDescriptor>,
    annotations: usize,
) -> Result<(), ExportError> {
    let io = |e: std::io::Error| ExportError::Io(e);
    let mut header = BytesStart::new("HEADER");
    header.push_attribute(("MEDIA_FILE", ""));
    header.push_attribute(("TIME_UNITS", "milliseconds"));
    w.write_event(Event::Start(header)).map_err(io)?;
    if let Some(m) = media {
        let mut d = BytesStart::new("MEDIA_DESCRIPTOR");
        d.push_attribute(("MEDIA_URL", m.url.as_str()));
        d.push_attribute(("MIME_TYPE", m.mime));
        if let Some(r) = &m.relative {
            d.push_attribute(("RELATIVE_MEDIA_URL", r.as_str()));
        }
        let origin = m.time_origin_ms.to_string();
        d.push_attribute(("TIME_ORIGIN", origin.as_str()));
        w.write_event(Event::Empty(d)).map_err(io)?;
    }
    let mut last = BytesStart::new("PROPERTY");
    last.push_attribute(("NAME", "lastUsedAnnotationId"));
    w.write_event(Event::Start(last)).map_err(io)?;
    w.write_event(Event::Text(BytesText::new(&annotations.to_string())))
        .map_err(io)?;
    w.write_event(Event::End(BytesEnd::new("PROPERTY")))
        .map_err(io)?;
    w.write_event(Event::End(BytesEnd::new("HEADER")))
        .map_err(io)?;

    Ok(())
}

/// Writes the annotations as an EAF 3.0 document; `date` is the document's date (RFC 3339), `media` the
/// session's media when it has one.
pub fn write_eaf<W: Write>(
    out: W,
    annotations: &[Annotation],
    media: Option<&MediaDescriptor>,
    date: &str,
) -> Result<(), ExportError> {
    let mut w = Writer::new_with_indent(out, b' ', 2);
    let io = |e: std::io::Error| ExportError::Io(e);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(io)?;
    let mut doc = BytesStart::new("ANNOTATION_DOCUMENT");
    doc.push_attribute(("AUTHOR", ""));
    doc.push_attribute(("DATE", date));
    doc.push_attribute(("FORMAT", "3.0"));
    doc.push_attribute(("VERSION", "3.0"));
    doc.push_attribute(("xmlns:xsi", "http://www.w3.org/2001/XMLSchema-instance"));
    doc.push_attribute((
        "xsi:noNamespaceSchemaLocation",
        "http://www.mpi.nl/tools/elan/EAFv3.0.xsd",
    ));
    w.write_event(Event::Start(doc)).map_err(io)?;

    header(&mut w, media, annotations.len())?;

    // one time slot per distinct time, in time order
    let mut slots: BTreeMap<u64, usize> = BTreeMap::new();
    for a in annotations {
        let (b, e) = span(a);
        slots.insert(b, 0);
        slots.insert(e, 0);
    }
    for (i, v) in slots.values_mut().enumerate() {
        *v = i + 1;
    }
    w.write_event(Event::Start(BytesStart::new("TIME_ORDER")))
        .map_err(io)?;
    for (t, id) in &slots {
        let mut s = BytesStart::new("TIME_SLOT");
        let id = format!("ts{id}");
        let t = t.to_string();
        s.push_attribute(("TIME_SLOT_ID", id.as_str()));
        s.push_attribute(("TIME_VALUE", t.as_str()));
        w.write_event(Event::Empty(s)).map_err(io)?;
    }
    w.write_event(Event::End(BytesEnd::new("TIME_ORDER")))
        .map_err(io)?;

    // the tiers in the order they first appear
    let mut tiers: Vec<&str> = Vec::new();
    for a in annotations {
        if !tiers.contains(&a.tier) {
            tiers.push(a.tier);
        }
    }
    let mut next_id = 1;
    for tier in tiers {
        let mut t = BytesStart::new("TIER");
        t.push_attribute(("LINGUISTIC_TYPE_REF", LINGUISTIC_TYPE));
        t.push_attribute(("TIER_ID", tier));
        w.write_event(Event::Start(t)).map_err(io)?;
        for a in annotations.iter().filter(|a| a.tier == tier) {
            let (b, e) = span(a);
            w.write_event(Event::Start(BytesStart::new("ANNOTATION")))
                .map_err(io)?;
            let mut al = BytesStart::new("ALIGNABLE_ANNOTATION");
            let id = format!("a{next_id}");
            next_id += 1;
            let (r1, r2) = (format!("ts{}", slots[&b]), format!("ts{}", slots[&e]));
            al.push_attribute(("ANNOTATION_ID", id.as_str()));
            al.push_attribute(("TIME_SLOT_REF1", r1.as_str()));
            al.push_attribute(("TIME_SLOT_REF2", r2.as_str()));
            w.write_event(Event::Start(al)).map_err(io)?;
            w.write_event(Event::Start(BytesStart::new("ANNOTATION_VALUE")))
                .map_err(io)?;
            w.write_event(Event::Text(BytesText::new(&xml_text(&a.text))))
                .map_err(io)?;
            w.write_event(Event::End(BytesEnd::new("ANNOTATION_VALUE")))
                .map_err(io)?;
            w.write_event(Event::End(BytesEnd::new("ALIGNABLE_ANNOTATION")))
                .map_err(io)?;
            w.write_event(Event::End(BytesEnd::new("ANNOTATION")))
                .map_err(io)?;
        }
        w.write_event(Event::End(BytesEnd::new("TIER")))
            .map_err(io)?;
    }
    let mut lt = BytesStart::new("LINGUISTIC_TYPE");
    lt.push_attribute(("GRAPHIC_REFERENCES", "false"));
    lt.push_attribute(("LINGUISTIC_TYPE_ID", LINGUISTIC_TYPE));
    lt.push_attribute(("TIME_ALIGNABLE", "true"));
    w.write_event(Event::Empty(lt)).map_err(io)?;
    w.write_event(Event::End(BytesEnd::new("ANNOTATION_DOCUMENT")))
        .map_err(io)?;
    w.into_inner().write_all(b"\n")?;
    Ok(())
}

/// An annotation's begin and end in milliseconds, the end at least a millisecond after the begin (ELAN
/// wants annotations that last).
fn span(a: &Annotation) -> (u64, u64) {
    let b = ms(a.begin_us);
    (b, ms(a.end_us).max(b + 1))
}

/// The tier that says how the document's clock meets the media's.
pub const MEDIA_TIER: &str = "Media";

/// The annotations on the media's clock when the document is on it: each time moved onto the media's,
/// what falls before the media's start put at its start, and a note at the start on the `Media` tier
/// saying so. The annotations as they are on the session's clock.
fn on_clock(mut annotations: Vec<Annotation>, media: Option<&MediaDescriptor>) -> Vec<Annotation> {
    let Some(MediaDescriptor {
        clock:
            clock @ DocumentClock::Media {
                session_us_at_media_zero,
                speed,
            },
        ..
    }) = media
    else {
        return annotations;
    };
    let mut before = 0usize;
    for a in &mut annotations {
        let (begin, early) = clock.at(a.begin_us);
        let (end, _) = clock.at(a.end_us);
        before += usize::from(early);
        a.begin_us = begin;
        a.end_us = end.max(begin);
    }
    let start_s = session_us_at_media_zero / 1e6;
    let mut text = if start_s >= 0.0 {
        format!(
            "Times are the video's: it starts {start_s:.3} s into the session (a session time t is at (t - {start_s:.3} s)"
        )
    } else {
        format!(
            "Times are the video's: the session starts {:.3} s into it (a session time t is at (t + {:.3} s)",
            -start_s, -start_s
        )
    };
    #[allow(clippy::float_cmp)]
    if *speed == 1.0 {
        text.push(')');
    } else {
        text.push_str(&format!(" / {speed}, the session's pace over the video's)"));
    }
    if before > 0 {
        text.push_str(&format!(
            "; {before} annotation{} began before the video's start and {} put at 0",
            if before == 1 { "" } else { "s" },
            if before == 1 { "is" } else { "are" }
        ));
    }
    annotations.insert(
        0,
        Annotation {
            tier: MEDIA_TIER,
            begin_us: 0,
            end_us: 1000,
            text,
        },
    );
    annotations
}

/// Writes a recording as an ELAN document for a file in `out_dir`: its annotations and its review notes
/// (as [`super::export::write_elan_with_notes`]), and its video linked: the media side file's (a camcorder
/// aligned to it, or given by hand), else the room's video the session recorded. When the video starts
/// after the session (its own camera always does, a camcorder switched on late does) or runs at another
/// pace, the document's times are the video's, so that ELAN links it whichever started first. Returns the
/// warnings (notes' lines that could not be read, a media side file that could not, a video not there).
pub fn write_session_eaf<W: Write>(
    out: W,
    rec: &super::Recording,
    out_dir: &Path,
) -> Result<Vec<String>, ExportError> {
    let notes = super::notes::SideNotes::load(&super::notes::SideNotes::path_for(&rec.path))?;
    let mut warnings = notes.warnings.clone();
    let media = match super::media::VideoMap::of(&rec.path, &rec.events) {
        Ok(Some(map)) => {
            if !map.path.is_file() {
                warnings.push(format!(
                    "{}: linked, but it is not there (ELAN will ask where it is)",
                    map.path.display()
                ));
            }
            Some(MediaDescriptor::of(&map, out_dir))
        }
        Ok(None) => None,
        Err(e) => {
            warnings.push(format!("{}: not linked", crate::files::chain(&e)));
            None
        }
    };
    let annotations = on_clock(
        super::export::annotations(rec, &notes.notes),
        media.as_ref(),
    );
    write_eaf(out, &annotations, media.as_ref(), &rec.header.started_wall)?;
    Ok(warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_relative_to_the_documents_folder() {
        assert_eq!(
            relative_path(Path::new("/a/b/report/elan"), Path::new("/a/b/x.mkv")).as_deref(),
            Some("./../../x.mkv")
        );
        assert_eq!(
            relative_path(Path::new("/a/b"), Path::new("/a/b/c/x.mkv")).as_deref(),
            Some("./c/x.mkv")
        );
        assert_eq!(xml_text("a\u{1}b\tc"), "a b c");
    }
}
