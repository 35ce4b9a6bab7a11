//! The ELAN document (EAF 3.0) of a recorded session, read back as ELAN reads it: the document's structure
//! in the schema's order, every annotation on time slots that exist, the annotations equal to the
//! tab-delimited export's, and the session's media linked with its path and time origin.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{bin, data, run, stdout};
use quick_xml::events::Event;

/// What an EAF document holds: the top-level elements in order, the media descriptors' attributes, and each
/// annotation as (tier, begin ms, end ms, text).
struct Eaf {
    top: Vec<String>,
    format: String,
    media: Vec<HashMap<String, String>>,
    annotations: Vec<(String, u64, u64, String)>,
}

fn attrs(e: &quick_xml::events::BytesStart<'_>) -> HashMap<String, String> {
    e.attributes()
        .map(|a| {
            let a = a.unwrap();
            (
                a.key.as_ref().to_string(),
                a.normalized_value(quick_xml::XmlVersion::Explicit1_0)
                    .unwrap()
                    .into_owned(),
            )
        })
        .collect()
}

fn parse(text: &str) -> Eaf {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut depth = 0;
    let mut top = Vec::new();
    let mut format = String::new();
    let mut media = Vec::new();
    let mut slots: HashMap<String, u64> = HashMap::new();
    let mut types = Vec::new();
    let mut tier_refs = Vec::new();
    let mut tier = String::new();
    let mut open: Option<(String, String)> = None;
    let mut value = String::new();
    let mut raw = Vec::new();
    loop {
        let ev = reader.read_event().unwrap();
        let (start, empty) = match &ev {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            _ => (None, false),
        };
        if let Some(e) = start {
            let name = e.name().as_ref().to_string();
            let a = attrs(&e);
            if depth == 1 {
                top.push(name.clone());
            }
            match name.as_str() {
                "ANNOTATION_DOCUMENT" => format.clone_from(&a["FORMAT"]),
                "MEDIA_DESCRIPTOR" => media.push(a),
                "TIME_SLOT" => {
                    slots.insert(a["TIME_SLOT_ID"].clone(), a["TIME_VALUE"].parse().unwrap());
                }
                "TIER" => {
                    tier.clone_from(&a["TIER_ID"]);
                    tier_refs.push(a["LINGUISTIC_TYPE_REF"].clone());
                }
                "LINGUISTIC_TYPE" => types.push(a["LINGUISTIC_TYPE_ID"].clone()),
                "ALIGNABLE_ANNOTATION" => {
                    open = Some((a["TIME_SLOT_REF1"].clone(), a["TIME_SLOT_REF2"].clone()));
                }
                "ANNOTATION_VALUE" => value.clear(),
                _ => {}
            }
            if !empty {
                depth += 1;
            }
            continue;
        }
        match ev {
            Event::Text(t) => value.push_str(&t.xml10_content()),
            Event::GeneralRef(r) => {
                let name = r.clone().into_inner().into_owned();
                value.push_str(match name.as_str() {
                    "amp" => "&",
                    "lt" => "<",
                    "gt" => ">",
                    "quot" => "\"",
                    "apos" => "'",
                    other => panic!("an unknown entity &{other};"),
                });
            }
            Event::End(e) => {
                depth -= 1;
                if e.name().as_ref() == "ANNOTATION_VALUE" {
                    let (r1, r2) = open.take().expect("a value inside an annotation");
                    raw.push((tier.clone(), slots[&r1], slots[&r2], value.clone()));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    for r in &tier_refs {
        assert!(types.contains(r), "tier type {r} is not declared");
    }
    Eaf {
        top,
        format,
        media,
        annotations: raw,
    }
}

/// The tab-delimited export's rows as (tier, begin ms, end ms, text), each lasting at least a millisecond.
fn tab_rows(text: &str) -> Vec<(String, u64, u64, String)> {
    let ms = |s: &str| (s.parse::<f64>().unwrap() * 1000.0).round() as u64;
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.splitn(4, '\t').collect();
            let b = ms(f[1]);
            (f[0].to_string(), b, ms(f[2]).max(b + 1), f[3].to_string())
        })
        .collect()
}

fn copy_session(dir: &Path, name: &str) -> std::path::PathBuf {
    let to = dir.join(name);
    std::fs::copy(data(&format!("report-sessions/{name}")), &to).unwrap();
    to
}

#[test]
fn an_eaf_holds_the_tab_exports_annotations_in_the_schemas_order() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_session(d, "TD-1.ron");
    let tab = stdout(&run(&["export", "TD-1.ron", "--format", "elan"], d));
    run(
        &["export", "TD-1.ron", "--format", "eaf", "-o", "TD-1.eaf"],
        d,
    );
    let eaf = parse(&std::fs::read_to_string(d.join("TD-1.eaf")).unwrap());
    assert_eq!(eaf.format, "3.0");
    let mut top = eaf.top.clone();
    top.dedup();
    assert_eq!(top, ["HEADER", "TIME_ORDER", "TIER", "LINGUISTIC_TYPE"]);
    assert!(eaf.media.is_empty(), "no media side file: no media linked");
    let mut from_eaf = eaf.annotations.clone();
    let mut from_tab = tab_rows(&tab);
    assert!(from_tab.len() > 50, "{}", from_tab.len());
    from_eaf.sort();
    from_tab.sort();
    assert_eq!(from_eaf, from_tab);
    // never over a recording, and a second session is refused (one video per document)
    let out = bin()
        .args([
            "export", "TD-1.ron", "--format", "eaf", "-o", "TD-1.ron", "--force",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    copy_session(d, "TD-2.ron");
    let out = bin()
        .args(["export", "TD-1.ron", "TD-2.ron", "--format", "eaf"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("one session at a time"));
}

/// With a media side file, the document links the media: its absolute URL, its path relative to the
/// document, its MIME type and the media time of the session's start; `report` writes one document per
/// session beside the tab-delimited one. A media file that starts after the session is said, not linked.
#[test]
fn an_eaf_links_the_sessions_media_with_its_time_origin_and_report_writes_one_per_session() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = d.join("s");
    std::fs::create_dir(&s).unwrap();
    copy_session(&s, "TD-1.ron");
    copy_session(&s, "ASD-1.ron");
    std::fs::write(s.join("TD-1.video.mkv"), b"not decoded here").unwrap();
    std::fs::write(
        s.join("TD-1.media.ron"),
        r#"(file: "TD-1.video.mkv", offset_s: 3.217, confidence: 0.9, method: "audio")"#,
    )
    .unwrap();
    run(
        &[
            "export",
            "s/TD-1.ron",
            "--format",
            "eaf",
            "-o",
            "s/TD-1.eaf",
        ],
        d,
    );
    let eaf = parse(&std::fs::read_to_string(s.join("TD-1.eaf")).unwrap());
    let [m] = eaf.media.as_slice() else {
        panic!("one media descriptor: {:?}", eaf.media)
    };
    let real = std::fs::canonicalize(s.join("TD-1.video.mkv")).unwrap();
    assert_eq!(m["MEDIA_URL"], format!("file://{}", real.display()));
    assert_eq!(m["RELATIVE_MEDIA_URL"], "./TD-1.video.mkv");
    assert_eq!(m["MIME_TYPE"], "video/x-matroska");
    assert_eq!(m["TIME_ORIGIN"], "3217");

    let out = run(&["report", "s"], d);
    let written = stdout(&out);
    for stem in ["TD-1", "ASD-1"] {
        assert!(written.contains(&format!("elan/{stem}.eaf")), "{written}");
        assert!(s.join(format!("report/elan/{stem}.txt")).is_file());
    }
    let in_report = parse(&std::fs::read_to_string(s.join("report/elan/TD-1.eaf")).unwrap());
    assert_eq!(
        in_report.media[0]["RELATIVE_MEDIA_URL"],
        "./../../TD-1.video.mkv"
    );
    assert_eq!(in_report.annotations.len(), eaf.annotations.len());
    let plain = parse(&std::fs::read_to_string(s.join("report/elan/ASD-1.eaf")).unwrap());
    assert!(plain.media.is_empty());

    std::fs::write(
        s.join("TD-1.media.ron"),
        r#"(file: "TD-1.video.mkv", offset_s: -2.5, confidence: 1.0, method: "manual")"#,
    )
    .unwrap();
    let out = run(&["export", "s/TD-1.ron", "--format", "eaf"], d);
    assert!(parse(&stdout(&out)).media.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("starts 2.500 s after the session"));
    // a damaged media side file is said, and the document still written
    std::fs::write(s.join("TD-1.media.ron"), "(file: ").unwrap();
    let out = run(&["export", "s/TD-1.ron", "--format", "eaf"], d);
    assert!(String::from_utf8_lossy(&out.stderr).contains("TD-1.media.ron"));
    assert!(!parse(&stdout(&out)).annotations.is_empty());

    // the room's own video, without a side file, starts after the session: said, not linked
    std::fs::remove_file(s.join("TD-1.media.ron")).unwrap();
    let text = std::fs::read_to_string(s.join("TD-1.ron")).unwrap();
    let (head, rest) = text.split_once('\n').unwrap();
    std::fs::write(
        s.join("TD-1.ron"),
        format!(
            "{head}\n(t_us:640000,kind:MediaStarted(file:\"TD-1.video.mkv\",session_us_at_media_zero:640000,speed:1.0))\n{rest}"
        ),
    )
    .unwrap();
    let out = run(&["export", "s/TD-1.ron", "--format", "eaf"], d);
    assert!(parse(&stdout(&out)).media.is_empty());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("TD-1.video.mkv: the room's video starts 0.640 s after the session"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
