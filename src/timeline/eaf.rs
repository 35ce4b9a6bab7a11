//! A session as an ELAN document (EAF 3.0): the tiers of the tab-delimited export, each annotation on two
//! time slots in milliseconds, and the session's media linked (`MEDIA_DESCRIPTOR` with the file's URL, its
//! path relative to the document, its MIME type and `TIME_ORIGIN`, the media time of the session's start),
//! so that ELAN opens the video with the annotations where they happened. Written with quick-xml, which
//! escapes what XML must; characters XML 1.0 cannot hold are written as spaces.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

use super::export::{Annotation, ExportError};
use super::media::MediaLink;

/// The linguistic type every tier of the document uses.
pub const LINGUISTIC_TYPE: &str = "kaspar-teach";

/// The media an ELAN document links, as its descriptor gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct MediaDescriptor {
    /// `file:` URL of the media's absolute path.
    pub url: String,
    /// The media's path relative to the document's folder (`./x.mkv`), when it can be given.
    pub relative: Option<String>,
    pub mime: &'static str,
    /// Milliseconds into the media at which the session starts (never negative: ELAN's origin is a point
    /// in the media).
    pub time_origin_ms: u64,
}

impl MediaDescriptor {
    /// The descriptor of a recording's media side file, for a document written into `out_dir`; `None`
    /// when the media starts after the session (a negative offset, which ELAN cannot express).
    pub fn of(link: &MediaLink, session: &Path, out_dir: &Path) -> Option<Self> {
        if link.offset_s < 0.0 {
            return None;
        }
        let media = link.media_path(session);
        let absolute = std::fs::canonicalize(&media).unwrap_or_else(|_| {
            std::env::current_dir()
                .map(|d| d.join(&media))
                .unwrap_or(media.clone())
        });
        let relative = real_folder(out_dir).and_then(|d| relative_path(&d, &absolute));
        Some(Self {
            url: format!("file://{}", absolute.display()),
            relative,
            mime: link.mime_type(),
            time_origin_ms: (link.offset_s * 1000.0).round() as u64,
        })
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

/// Writes a recording as an ELAN document for a file in `out_dir`: its annotations and its review notes
/// (as [`super::export::write_elan_with_notes`]), and its media side file's media linked. Returns the
/// warnings (notes' lines that could not be read, a media side file that could not, media that starts after
/// the session).
pub fn write_session_eaf<W: Write>(
    out: W,
    rec: &super::Recording,
    out_dir: &Path,
) -> Result<Vec<String>, ExportError> {
    let notes = super::notes::SideNotes::load(&super::notes::SideNotes::path_for(&rec.path))?;
    let mut warnings = notes.warnings.clone();
    let media = match MediaLink::load(&rec.path) {
        Ok(Some(link)) => {
            let d = MediaDescriptor::of(&link, &rec.path, out_dir);
            let media = link.media_path(&rec.path);
            if d.is_some() && !media.is_file() {
                warnings.push(format!(
                    "{}: linked, but it is not there (ELAN will ask where it is)",
                    media.display()
                ));
            }
            if d.is_none() {
                warnings.push(format!(
                    "{}: the media starts {:.3} s after the session, which ELAN's time origin cannot say: not \
                     linked",
                    MediaLink::path_for(&rec.path).display(),
                    -link.offset_s
                ));
            }
            d
        }
        Ok(None) => {
            if let Some((file, zero_us)) = rec.events.iter().find_map(|e| match &e.kind {
                super::EventKind::MediaStarted {
                    file,
                    session_us_at_media_zero,
                    ..
                } => Some((file, *session_us_at_media_zero)),
                _ => None,
            }) {
                #[allow(clippy::cast_precision_loss)]
                let after = zero_us as f64 / 1e6;
                warnings.push(format!(
                    "{file}: the room's video starts {after:.3} s after the session, which ELAN's time origin \
                     cannot say: not linked"
                ));
            }
            None
        }
        Err(e) => {
            warnings.push(format!("{}: not linked", crate::files::chain(&e)));
            None
        }
    };
    write_eaf(
        out,
        &super::export::annotations(rec, &notes.notes),
        media.as_ref(),
        &rec.header.started_wall,
    )?;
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
