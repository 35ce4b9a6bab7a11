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
    // and, not from the export's own functions: every press the recording's lines hold is on the Press
    // tier at its time (to the millisecond) with its colour, and nothing else is
    let recording = std::fs::read_to_string(d.join("TD-1.ron")).unwrap();
    let mut presses: Vec<(u64, String)> = recording
        .lines()
        .filter(|l| l.contains(",kind:Feedback(value:") && l.contains("accepted:true"))
        .map(|l| {
            let us: u64 = l["(t_us:".len()..l.find(',').unwrap()].parse().unwrap();
            let colour = if l.contains("value:Green") {
                "green"
            } else {
                "red"
            };
            ((us + 500) / 1000, colour.to_string())
        })
        .collect();
    let mut pressed: Vec<(u64, String)> = eaf
        .annotations
        .iter()
        .filter(|a| a.0 == "Press")
        .map(|a| (a.1, a.3.split(' ').nth(1).unwrap().to_string()))
        .collect();
    presses.sort();
    pressed.sort();
    assert_eq!(presses.len(), 9);
    assert_eq!(pressed, presses);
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
    // a video that starts after the session is linked with the annotations on its clock: 2.5 s earlier
    let out = run(&["export", "s/TD-1.ron", "--format", "eaf"], d);
    let late = parse(&stdout(&out));
    assert_eq!(late.media.len(), 1);
    assert_eq!(late.media[0]["TIME_ORIGIN"], "0");
    let first_press = |e: &Eaf| {
        e.annotations
            .iter()
            .filter(|a| a.0 == "Press")
            .map(|a| a.1)
            .min()
            .unwrap()
    };
    assert_eq!(first_press(&late) + 2500, first_press(&eaf));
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
    // the room's own video, without a side file, started 0.640 s after the session: linked on its clock
    let out = run(&["export", "s/TD-1.ron", "--format", "eaf"], d);
    let own = parse(&stdout(&out));
    assert_eq!(
        own.media.len(),
        1,
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        own.media[0]["RELATIVE_MEDIA_URL"], "./s/TD-1.video.mkv",
        "the recorded video beside the recording, from the document's folder"
    );
    assert_eq!(first_press(&own) + 640, first_press(&eaf));
}

/// A media path with a space, `#`, `%` or a non-ASCII letter is percent-encoded in both URLs, as a URL
/// must be (XML escaping alone leaves ELAN a broken link).
#[test]
fn the_media_urls_are_percent_encoded() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_session(d, "TD-1.ron");
    let name = "room #1 50% é.mkv";
    std::fs::write(d.join(name), b"not decoded here").unwrap();
    std::fs::write(
        d.join("TD-1.media.ron"),
        format!(r#"(file: "{name}", offset_s: 1.0, confidence: 1.0, method: "manual")"#),
    )
    .unwrap();
    let out = run(&["export", "TD-1.ron", "--format", "eaf"], d);
    let eaf = parse(&stdout(&out));
    let m = &eaf.media[0];
    assert_eq!(
        m["RELATIVE_MEDIA_URL"],
        "./room%20%231%2050%25%20%C3%A9.mkv"
    );
    let real = std::fs::canonicalize(d).unwrap();
    assert_eq!(
        m["MEDIA_URL"],
        format!("file://{}/room%20%231%2050%25%20%C3%A9.mkv", real.display())
    );
}

/// The document read by pympi (`tools/eaf_read.py`, in `.venv-sdk`), an EAF reader of its own.
fn pympi(eaf: &Path) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv-sdk/bin/python");
    assert!(
        python.exists(),
        "pympi's Python is missing: run tools/setup-debian.sh (it installs pympi-ling into .venv-sdk)"
    );
    let out = std::process::Command::new(python)
        .arg(root.join("tools/eaf_read.py"))
        .arg(eaf)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pympi could not read {}: {}",
        eaf.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A video of the session's clock for a camcorder switched on `start_ms` of session time after the session
/// (negative: before it), `seconds` long, 5 frames a second, each frame showing its session time as the test
/// camera draws it: made by GStreamer here, not by the program.
fn camcorder(path: &Path, start_ms: i64, seconds: u64) {
    use gstreamer::prelude::*;
    use kaspar_teach::media::clock_picture;
    gstreamer::init().unwrap();
    let (w, h, fps) = (640usize, 120usize, 5u64);
    let description = format!(
        "appsrc name=src format=time caps=video/x-raw,format=RGB,width={w},height={h},framerate={fps}/1 ! \
         videoconvert ! vp8enc deadline=1 keyframe-max-dist=5 ! matroskamux ! filesink location={}",
        path.display()
    );
    let pipeline = gstreamer::parse::launch(&description)
        .unwrap()
        .downcast::<gstreamer::Pipeline>()
        .unwrap();
    let src = pipeline
        .by_name("src")
        .unwrap()
        .downcast::<gstreamer_app::AppSrc>()
        .unwrap();
    pipeline.set_state(gstreamer::State::Playing).unwrap();
    for n in 0..seconds * fps {
        let media_ms = n * 1000 / fps;
        let shown = u64::try_from(start_ms + i64::try_from(media_ms).unwrap()).unwrap_or(0);
        let mut buffer = gstreamer::Buffer::from_mut_slice(clock_picture::draw(shown, w, h));
        let b = buffer.get_mut().unwrap();
        b.set_pts(gstreamer::ClockTime::from_mseconds(media_ms));
        b.set_duration(gstreamer::ClockTime::from_mseconds(1000 / fps));
        src.push_buffer(buffer).unwrap();
    }
    src.end_of_stream().unwrap();
    let bus = pipeline.bus().unwrap();
    for msg in bus.iter_timed(gstreamer::ClockTime::from_seconds(300)) {
        match msg.view() {
            gstreamer::MessageView::Eos(_) => break,
            gstreamer::MessageView::Error(e) => panic!("encoding failed: {}", e.error()),
            _ => {}
        }
    }
    pipeline.set_state(gstreamer::State::Null).unwrap();
}

/// Where the video shows session time `t_ms`, in media seconds, read from its own frames: the two frames
/// after the one shown at `near` (their time stamps and the clocks drawn in them), and the line through them.
fn shown_at(reader: &kaspar_teach::media::frames::FrameReader, near: f64, t_ms: u64) -> f64 {
    use kaspar_teach::media::clock_picture;
    use std::time::Duration;
    let here = reader
        .frame_at(Duration::from_secs_f64(near.max(0.0)))
        .unwrap();
    let a_pts = here.end.expect("a frame's end");
    let a = reader.frame_at(a_pts).unwrap();
    let b_pts = a.end.expect("a frame's end");
    let b = reader.frame_at(b_pts).unwrap();
    let clock = |f: &kaspar_teach::media::frames::Frame| {
        clock_picture::read(&f.rgb, f.width, f.height).expect("a clock in the frame") as f64
    };
    let (ca, cb) = (clock(&a), clock(&b));
    assert!(cb > ca, "the clock runs: {ca} then {cb}");
    let (pa, pb) = (a_pts.as_secs_f64(), b_pts.as_secs_f64());
    pa + (t_ms as f64 - ca) * (pb - pa) / (cb - ca)
}

/// Every press annotation of the document pympi read, with the time origin, at the media time where the
/// video shows that press's session time (within 10 ms); the presses before the video's start at 0 and
/// counted in the `Media` tier's note. Returns how many were checked against the picture.
fn presses_land_where_the_video_shows_them(
    doc: &serde_json::Value,
    rec: &kaspar_teach::timeline::Recording,
    video: &Path,
) -> usize {
    use kaspar_teach::timeline::EventKind;
    let media = doc["media"].as_array().unwrap();
    assert_eq!(media.len(), 1, "one video linked: {media:?}");
    let origin_ms: f64 = media[0]["TIME_ORIGIN"]
        .as_str()
        .map_or(0.0, |o| o.parse().unwrap());
    let presses: Vec<u64> = rec
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Feedback { .. }))
        .map(|e| e.t_us)
        .collect();
    let annotated: Vec<f64> = doc["tiers"]["Press"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a[0].as_f64().unwrap())
        .collect();
    assert_eq!(
        annotated.len(),
        presses.len(),
        "a press annotation per press"
    );
    assert!(presses.len() >= 5);
    let reader = kaspar_teach::media::frames::FrameReader::open(video, 640, 480).unwrap();
    let period = reader.period().unwrap().as_secs_f64();
    let end = reader.duration().unwrap().as_secs_f64();
    let (mut checked, mut before) = (0, 0);
    for (&t_us, &begin_ms) in presses.iter().zip(&annotated) {
        let m = (begin_ms + origin_ms) / 1000.0;
        if m == 0.0 {
            before += 1;
            continue;
        }
        if m + 3.0 * period > end {
            continue;
        }
        let truth = shown_at(&reader, m - period, t_us / 1000);
        assert!(
            (m - truth).abs() <= 0.010,
            "the press at {} ms of the session is at {m:.4} s in the document, the video shows it at \
             {truth:.4} s",
            t_us / 1000
        );
        checked += 1;
    }
    if before > 0 {
        let note = doc["tiers"]["Media"][0][2].as_str().unwrap();
        assert!(
            note.contains("began before the video's start") && note.contains("put at 0"),
            "{note}"
        );
    }
    checked
}

/// The room's own video (`--camera test`, which always starts a little after the session): its document,
/// read by pympi, links the video, on the video's clock, and each press lands where the video shows it; so
/// does `report`'s.
#[test]
fn the_test_cameras_video_is_linked_in_elan_and_each_press_lands_where_the_video_shows_it() {
    use kaspar_teach::timeline::read_timeline;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run(
        &[
            "headless", "--speed", "20", "--seed", "3", "--camera", "test", "--out", "s.ron",
        ],
        d,
    );
    let out = run(&["export", "s.ron", "--format", "eaf", "-o", "s.eaf"], d);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(!said.contains("not linked"), "{said}");
    let doc = pympi(&d.join("s.eaf"));
    let real = std::fs::canonicalize(d.join("s.video.mkv")).unwrap();
    assert_eq!(
        doc["media"][0]["MEDIA_URL"],
        format!("file://{}", real.display())
    );
    assert_eq!(doc["media"][0]["RELATIVE_MEDIA_URL"], "./s.video.mkv");
    let rec = read_timeline(&d.join("s.ron")).unwrap();
    let checked = presses_land_where_the_video_shows_them(&doc, &rec, &d.join("s.video.mkv"));
    assert!(checked >= 5, "{checked} presses checked against the video");
    let note = doc["tiers"]["Media"][0][2].as_str().unwrap();
    assert!(note.starts_with("Times are the video's"), "{note}");

    std::fs::create_dir(d.join("r")).unwrap();
    std::fs::rename(d.join("s.ron"), d.join("r/s.ron")).unwrap();
    std::fs::rename(d.join("s.video.mkv"), d.join("r/s.video.mkv")).unwrap();
    run(&["report", "r"], d);
    let doc = pympi(&d.join("r/report/elan/s.eaf"));
    assert_eq!(doc["media"][0]["RELATIVE_MEDIA_URL"], "./../../s.video.mkv");
    let rec = read_timeline(&d.join("r/s.ron")).unwrap();
    assert!(presses_land_where_the_video_shows_them(&doc, &rec, &d.join("r/s.video.mkv")) >= 5);
}

/// A camcorder switched on 2.5 s after the session (and one switched on 2.5 s before it), aligned by a
/// media side file: pympi reads the video linked and every press where the video shows it; what came before
/// the late video's start is at 0 and counted in the note.
#[test]
fn a_camcorder_started_late_or_early_is_linked_and_each_press_lands_where_its_video_shows_it() {
    use kaspar_teach::timeline::read_timeline;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = copy_session(d, "TD-1.ron");
    let rec = read_timeline(&s).unwrap();
    let seconds = rec.events.last().unwrap().t_us / 1_000_000 + 2;
    for (offset_s, start_ms) in [(-2.5, 2500), (2.5, -2500)] {
        let video = d.join("cam.mkv");
        let _ = std::fs::remove_file(&video);
        camcorder(&video, start_ms, seconds + 3);
        std::fs::write(
            d.join("TD-1.media.ron"),
            format!(
                r#"(file: "cam.mkv", offset_s: {offset_s}, confidence: 1.0, method: "manual")"#
            ),
        )
        .unwrap();
        let eaf = d.join(format!("late{start_ms}.eaf"));
        let out = run(
            &[
                "export",
                "TD-1.ron",
                "--format",
                "eaf",
                "-o",
                eaf.file_name().unwrap().to_str().unwrap(),
            ],
            d,
        );
        assert!(
            !String::from_utf8_lossy(&out.stderr).contains("not linked"),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc = pympi(&eaf);
        let origin = doc["media"][0]["TIME_ORIGIN"].as_str().unwrap_or("0");
        if offset_s > 0.0 {
            assert_eq!(origin, "2500", "the session starts 2.5 s into the video");
        }
        let checked = presses_land_where_the_video_shows_them(&doc, &rec, &video);
        assert!(
            checked >= 5,
            "{checked} presses checked at offset {offset_s}"
        );
    }
}
