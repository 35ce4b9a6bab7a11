//! Every parser of outside input, fed random bytes and random mutations of valid inputs a few thousand times
//! on the stable toolchain (many of the same parsers have `cargo fuzz` targets under fuzz/ for longer runs),
//! and hostile inputs made by hand: none may panic, hang or claim more bytes than it was given, the decoders
//! must find a valid packet again after garbage, and a bad file or message gives an error (or, for the
//! tolerant readers, a warning for its line) that says what is wrong in at most a few lines. The servo
//! protocols, the HID reports, the configuration, body, script, key-map and box-list readers, the timeline
//! reader, the IrisTK broker's wire (header lines, events' JSON, subscription filters), the questionnaire file
//! and a recording's side files (review notes, children's answers). Inputs that once broke a parser are kept
//! under tests/data/fuzz/ and replayed here.

use std::path::Path;

use kaspar_teach::buttons::keymap::KeyMap;
use kaspar_teach::buttons::{
    BoxMapping, BoxRegistry, learn_mapping, learn_stop_switch, parse_report,
};
use kaspar_teach::config::Config;
use kaspar_teach::iristk::events::{Asked, asked, taken};
use kaspar_teach::iristk::wire::{self, Header, NameFilter, parse_event_body};
use kaspar_teach::questionnaire::Questionnaire;
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::{dynamixel, herkulex, maestro};
use kaspar_teach::run::driver::Script;
use kaspar_teach::session::Command;
use kaspar_teach::timeline::answers::Answers;
use kaspar_teach::timeline::notes::SideNotes;
use proptest::prelude::*;

/// Inputs per run for each parser that reads bytes in memory (the guide's table gives these counts).
const CASES: u32 = 2000;
/// Inputs per run for each parser that reads a file (each input is written to a file first).
const FILE_CASES: u32 = 300;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn file_config() -> ProptestConfig {
    ProptestConfig {
        cases: FILE_CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// The longest message a parser's error may have: it quotes at most an excerpt of what it was given, so a
/// hostile input of megabytes gives a message of a line or two (and a warning that fits a recording's line).
const MAX_MESSAGE: usize = 1024;

fn clear(e: &dyn std::error::Error) -> Result<String, TestCaseError> {
    let message = kaspar_teach::files::chain(e);
    prop_assert!(!message.trim().is_empty(), "an error that says nothing");
    prop_assert!(
        message.len() <= MAX_MESSAGE,
        "an error of {} bytes: {}...",
        message.len(),
        &message[..message.floor_char_boundary(200)]
    );
    Ok(message)
}

/// A valid input with some of its bytes changed, removed or repeated.
fn mutated(valid: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec((0..valid.len().max(1), any::<u8>(), 0u8..3), 0..8).prop_map(
        move |edits| {
            let mut v = valid.to_vec();
            for (at, byte, how) in edits {
                let at = at.min(v.len().saturating_sub(1));
                match how {
                    0 if !v.is_empty() => v[at] = byte,
                    1 if !v.is_empty() => {
                        v.remove(at);
                    }
                    _ => v.insert(at.min(v.len()), byte),
                }
            }
            v
        },
    )
}

fn bytes() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(any::<u8>(), 0..300)
}

/// Decodes a stream the way the drivers and the simulator do: on `Skip(n)` drop n bytes and go on. Every
/// step must consume what it claims and stay within the buffer.
fn drain(mut buf: &[u8], decode: impl Fn(&[u8]) -> Result<usize, Option<usize>>) -> usize {
    let mut packets = 0;
    loop {
        match decode(buf) {
            Ok(used) => {
                assert!(
                    used > 0 && used <= buf.len(),
                    "used {used} of {}",
                    buf.len()
                );
                buf = &buf[used..];
                packets += 1;
            }
            Err(Some(skip)) => {
                assert!(
                    skip > 0 && skip <= buf.len(),
                    "skip {skip} of {}",
                    buf.len()
                );
                buf = &buf[skip..];
            }
            Err(None) => return packets,
        }
    }
}

fn dxl(v2: bool) -> impl Fn(&[u8]) -> Result<usize, Option<usize>> {
    move |b: &[u8]| {
        let r = if v2 {
            dynamixel::decode_v2(b)
        } else {
            dynamixel::decode_v1(b)
        };
        match r {
            Ok((_, used)) => Ok(used),
            Err(dynamixel::Decode::Skip(n, _)) => Err(Some(n)),
            Err(dynamixel::Decode::Incomplete) => Err(None),
        }
    }
}

fn herk(b: &[u8]) -> Result<usize, Option<usize>> {
    herkulex::decode(b).map(|(_, used)| used)
}

fn maes(b: &[u8]) -> Result<usize, Option<usize>> {
    maestro::decode(b).map(|(_, used)| used)
}

/// Whether `buf` is nothing but whole packets.
fn all_packets(mut buf: &[u8], decode: impl Fn(&[u8]) -> Result<usize, Option<usize>>) -> bool {
    while !buf.is_empty() {
        match decode(buf) {
            Ok(used) => buf = &buf[used..],
            Err(_) => return false,
        }
    }
    true
}

/// Every bus of the shipped bodies and of a Protocol 2.0 body, as (body, bus).
fn sim_buses() -> Vec<(&'static BodyConfig, usize)> {
    static BODIES: std::sync::OnceLock<Vec<BodyConfig>> = std::sync::OnceLock::new();
    let bodies = BODIES.get_or_init(|| {
        let mut v2 = BodyConfig::kaspar_1c().unwrap();
        v2.buses[0].protocol = kaspar_teach::robot::Protocol::Dynamixel2;
        for j in &mut v2.joints {
            j.model = kaspar_teach::robot::body::ServoModel::Xm430;
        }
        vec![
            BodyConfig::kaspar_1c().unwrap(),
            BodyConfig::kaspar_3().unwrap(),
            v2,
        ]
    });
    bodies
        .iter()
        .flat_map(|b| (0..b.buses.len()).map(move |i| (b, i)))
        .collect()
}

proptest! {
    #![proptest_config(config())]

    /// The servo-side and driver-side packet decoders of the three protocols: after garbage they find the
    /// valid packets again within one packet's largest length (a garbage header can claim up to 255 bytes,
    /// and is waited for, as a real servo waits, before its checksum fails).
    #[test]
    fn packet_decoders_survive_garbage_and_resync(junk in bytes()) {
        let ping1 = dynamixel::encode_v1(1, dynamixel::inst::PING, &[]);
        let ping2 = dynamixel::encode_v2(1, dynamixel::inst::PING, &[]);
        let stat = herkulex::encode(1, herkulex::cmd::STAT, &[]);
        for (decode, packet) in [
            (Box::new(dxl(false)) as Box<dyn Fn(&[u8]) -> Result<usize, Option<usize>>>, &ping1),
            (Box::new(dxl(true)), &ping2),
            (Box::new(herk), &stat),
        ] {
            drain(&junk, &decode);
            let mut stream = junk.clone();
            let copies = 300 / packet.len() + 20;
            for _ in 0..copies {
                stream.extend_from_slice(packet);
            }
            // whatever the garbage swallowed, the packets after the longest packet it could claim come through
            let lost = 300 / packet.len() + 1;
            prop_assert!(drain(&stream, &decode) >= copies - lost, "{stream:02x?}");
        }
        drain(&junk, maes);
    }

    /// The simulated servos of every protocol, fed garbage and damaged packets in pieces of any size: they
    /// never panic, and whatever they answer is a sequence of whole, valid packets of their protocol.
    #[test]
    fn simulated_servos_take_any_bytes_and_answer_only_valid_packets(
        junk in bytes(),
        damaged in mutated(&[0xFF, 0xFF, 0x09, 0x02, 0x04, 0xC8, 0x36, 0x3A, 0x02]),
        cuts in proptest::collection::vec(1usize..40, 1..20),
    ) {
        for (body, bus) in sim_buses() {
            let mut sim = kaspar_teach::robot::sim::SimBus::model(body, bus);
            let mut stream = junk.clone();
            stream.extend_from_slice(&damaged);
            let mut answers = Vec::new();
            let mut rest = &stream[..];
            for &n in cuts.iter().cycle() {
                if rest.is_empty() {
                    break;
                }
                let (piece, more) = rest.split_at(n.min(rest.len()));
                answers.extend(sim.answer(piece));
                rest = more;
            }
            let protocol = body.buses[bus].protocol;
            let whole = match protocol {
                kaspar_teach::robot::Protocol::Dynamixel1 => all_packets(&answers, dxl(false)),
                kaspar_teach::robot::Protocol::Dynamixel2 => all_packets(&answers, dxl(true)),
                kaspar_teach::robot::Protocol::Herkulex => all_packets(&answers, herk),
                // the Maestro answers bare bytes
                kaspar_teach::robot::Protocol::Maestro => true,
            };
            prop_assert!(whole, "{protocol:?} answered {answers:02x?}");
        }
    }

    #[test]
    fn hid_reports_and_learning_never_panic(
        report in bytes(),
        idle in bytes(),
        green in bytes(),
        red in bytes(),
    ) {
        if let Ok(m) = learn_mapping(Some(&idle), &green, &red) {
            let _ = parse_report(&m, &report);
        }
        if let Ok(m) = learn_mapping(None, &green, &red) {
            let _ = parse_report(&m, &report);
        }
        if let Ok(m) = learn_stop_switch(&idle, &green) {
            let _ = parse_report(&m, &report);
        }
        let _ = parse_report(&BoxMapping::Keyboard { green: "G".into(), red: "R".into() }, &report);
    }

    #[test]
    fn configs_bodies_scripts_key_maps_and_box_lists_never_panic(
        config in mutated(include_bytes!("../assets/config.ron")),
        body in mutated(include_bytes!("../assets/robots/kaspar-3.ron")),
        script in mutated(include_bytes!("data/table1.ron")),
        keymap in mutated(include_bytes!("data/Default.skm")),
        junk in bytes(),
    ) {
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        let cfg = Config::from_ron(&text(&config));
        if let Ok(b) = BodyConfig::from_ron(&text(&body))
            && let Ok(c) = &cfg
        {
            let _ = b.check_against(c);
        }
        let _ = Script::from_ron(&text(&script));
        let _ = KeyMap::parse(&text(&keymap));
        for t in [text(&junk), text(&config), text(&body)] {
            let _ = Config::from_ron(&t);
            let _ = BodyConfig::from_ron(&t);
            let _ = Script::from_ron(&t);
            let _ = KeyMap::parse(&t);
            let _ = ron::from_str::<BoxRegistry>(&t);
        }
    }
}

proptest! {
    #![proptest_config(file_config())]

    /// The timeline reader on recordings with damaged lines: it reads what it can, with warnings, or refuses
    /// the file with a message, and never panics.
    #[test]
    fn the_timeline_reader_takes_damaged_files(damage in mutated(include_bytes!("data/fuzz/timeline-seed.ron"))) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.ron");
        std::fs::write(&path, &damage).unwrap();
        if let Ok(rec) = kaspar_teach::timeline::read_timeline(&path) {
            let _ = kaspar_teach::review::analysis::Analysis::new(vec![rec]);
        }
    }
}

/// Inputs that once broke a parser, replayed.
#[test]
fn kept_crash_inputs_stay_harmless() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let b = std::fs::read(&path).unwrap();
        let t = String::from_utf8_lossy(&b);
        drain(&b, dxl(false));
        drain(&b, dxl(true));
        drain(&b, herk);
        drain(&b, maes);
        let _ = Config::from_ron(&t);
        let _ = BodyConfig::from_ron(&t);
        let _ = Script::from_ron(&t);
        let _ = KeyMap::parse(&t);
        let _ = kaspar_teach::timeline::read_timeline(&path);
        for (body, bus) in sim_buses() {
            let _ = kaspar_teach::robot::sim::SimBus::model(body, bus).answer(&b);
        }
    }
}

// ---- IrisTK: the broker's header lines, the events' JSON bodies and what they ask, the subscription filters

/// Header lines as either side sends them, to damage.
fn header_line() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        mutated(b"EVENT sense.button 42"),
        mutated(b"EVENT action.kaspar.gesture 1048576"),
        mutated(b"CONNECT kaspar teach"),
        mutated(b"CONNECTED"),
        mutated(b"SUBSCRIBE sense.button;action.kaspar.** !action.kaspar.x"),
        mutated(b"CLOSE\r"),
        bytes(),
    ]
}

/// Event bodies as modules send them, to damage.
fn event_body() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        mutated(
            br#"{"class":"iristk.system.Event","event_name":"sense.button","event_sender":"box","button":"green"}"#
        ),
        mutated(
            br#"{"class":"iristk.system.Event","event_name":"action.kaspar.gesture","event_sender":"games","event_id":"games.7","name":"wave"}"#
        ),
        mutated(br#"{"class":"iristk.system.Event","event_sender":"m","button":"RED"}"#),
        bytes(),
    ]
}

/// Every name kaspar-teach publishes or takes, and a few it does neither with.
fn event_names() -> Vec<&'static str> {
    let mut names: Vec<&str> = kaspar_teach::iristk::SUBSCRIBES.split(';').collect();
    names.extend([
        "monitor.session.started",
        "monitor.kaspar.decision",
        "action.speech",
        "action.gesture",
        "monitor.kaspar.awaiting",
        "monitor.kaspar.trial",
        "monitor.kaspar.problem",
        "monitor.kaspar.stopped",
        "monitor.kaspar.released",
        "monitor.kaspar.refused",
        "monitor.session.ended",
        "",
        "sense.speech",
        "action.kaspar.stop.now",
    ]);
    names
}

/// What one header line gives: a header that is written back as the same line, or a clear error.
fn check_header(line: &str) -> Result<(), TestCaseError> {
    match Header::parse(line) {
        Ok(h) => {
            if let Header::Event { length, .. } = &h {
                prop_assert!(*length <= wire::MAX_EVENT_BYTES);
            }
            let again = h.line();
            prop_assert!(again.ends_with('\n'));
            prop_assert_eq!(Header::parse(&again[..again.len() - 1]), Ok(h));
        }
        Err(e) => {
            clear(&e)?;
        }
    }
    Ok(())
}

/// What one event body gives: an object with its class, or a clear error; and what each event kaspar-teach
/// takes would ask with it: a press, a stop or a command, or a clear error, never more than an excerpt of
/// what the module sent.
fn check_body(bytes: &[u8]) -> Result<(), TestCaseError> {
    for name in event_names() {
        match parse_event_body(name, bytes) {
            Ok(obj) => {
                prop_assert!(obj.contains_key("class"));
                match asked(name, &obj) {
                    Ok(None) => prop_assert!(taken(name).is_none(), "{name} taken, asked nothing"),
                    Ok(Some(Asked::Command(Command::Remote { source, command }))) => {
                        prop_assert!(source.len() <= 200, "{source}");
                        if let Command::Gesture(g) | Command::Pose(g) = *command {
                            prop_assert!(g.len() <= 400, "a name of {} bytes", g.len());
                        }
                    }
                    Ok(Some(_)) => prop_assert!(taken(name).is_some()),
                    Err(e) => {
                        clear(&e)?;
                    }
                }
            }
            Err(e) => {
                let m = clear(&e)?;
                prop_assert!(
                    ["not JSON", "not an object", "no class"].contains(&e.kind()),
                    "{m}"
                );
            }
        }
    }
    Ok(())
}

/// A filter a broker sent: read, it accepts or refuses every name at once, and it is written back as a
/// filter that decides every name the same way.
fn check_filter(text: &str) -> Result<(), TestCaseError> {
    let f = NameFilter::parse(text);
    let again = NameFilter::parse(&f.to_string());
    for name in event_names() {
        prop_assert_eq!(
            f.accepts(name),
            again.accepts(name),
            "{} for {:?}",
            name,
            text
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    /// The broker's header lines (`EVENT name length`, `CONNECT`, `SUBSCRIBE`, ...), damaged or random, with
    /// and without the `\r` of a Windows broker: a header, or an error quoting at most an excerpt.
    #[test]
    fn iristk_header_lines_read_back_or_fail_clearly(line in header_line()) {
        let text = String::from_utf8_lossy(&line);
        check_header(&text)?;
        check_header(&format!("{text}\r"))?;
    }

    /// Events' JSON bodies, damaged or random, for every event name: an IrisTK event, or an error naming
    /// the fault; what an accepted event asks is a press, a stop or a bounded command.
    #[test]
    fn iristk_event_bodies_are_events_or_fail_clearly(body in event_body()) {
        check_body(&body)?;
    }

    /// Subscription filters a broker relays, damaged or random.
    #[test]
    fn iristk_subscription_filters_decide_every_name(
        filter in prop_oneof![
            mutated(b"sense.button;action.kaspar.** !action.kaspar.pose;monitor.*.trial"),
            bytes(),
        ],
    ) {
        check_filter(&String::from_utf8_lossy(&filter))?;
    }
}

/// Runs `f` on its own thread and fails the test if it takes longer than `limit` (a parser that hangs on a
/// hostile input is as broken as one that panics).
fn within<T: Send + 'static>(
    limit: std::time::Duration,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("{what} took more than {limit:?}"))
}

/// Hostile and oversized inputs on the wire: a header line of a megabyte, lengths past the limit or past
/// any integer, an event's body cut at every byte, nested ten thousand deep, a megabyte long, a number no
/// float holds, a lone surrogate; each gives an error that quotes at most an excerpt, or an event.
#[test]
fn iristk_hostile_lines_and_bodies_fail_clearly() {
    let run = |r: Result<(), TestCaseError>| r.unwrap_or_else(|e| panic!("{e}"));
    let long = "EVENT ".to_string() + &"é".repeat(500_000) + " 12";
    for line in [
        long.as_str(),
        "EVENT sense.button 1048577",
        "EVENT sense.button 18446744073709551616",
        "EVENT sense.button -1",
        "EVENT  42",
        "EVENT sense.button 4 2",
        "CONNECT",
        "CONNECT a b c",
        "\r",
        "",
        "\0\0\0",
    ] {
        run(check_header(line));
    }
    assert_eq!(
        Header::parse("EVENT sense.button 1048577")
            .unwrap_err()
            .to_string(),
        "an event of 1048577 bytes (at most 1048576 are read)"
    );
    let valid =
        br#"{"class":"iristk.system.Event","event_sender":"games","name":"wave","button":"green"}"#;
    for cut in 0..valid.len() {
        run(check_body(&valid[..cut]));
    }
    let deep = "[".repeat(10_000) + &"]".repeat(10_000);
    let huge = format!(
        r#"{{"class":"x","event_sender":"{0}","name":"{0}","button":"{0}"}}"#,
        "g".repeat(1 << 20)
    );
    for body in [
        deep.as_bytes(),
        huge.as_bytes(),
        br#"{"class":"x","button":1e999}"#,
        br#"{"class":"x","button":"\ud800"}"#,
        b"{\"class\":\"x\",\"button\":\"\xff\"}",
        "\u{feff}{\"class\":\"x\"}".as_bytes(),
        b"{\"class\":\"x\"}\n",
        b"",
    ] {
        run(check_body(body));
    }
    // a huge button is quoted as an excerpt: the warning it becomes fits a recording's line
    let obj = parse_event_body("sense.button", huge.as_bytes()).unwrap();
    let e = asked("sense.button", &obj).unwrap_err().to_string();
    assert!(e.len() < 300, "{} bytes", e.len());
    assert!(e.contains("(1048576 bytes in all)"), "{e}");
}

/// A filter that would make a matcher that backtracks try every way to split a name (stars upon stars, a
/// broker's worst) is decided at once.
#[test]
fn iristk_hostile_filters_are_decided_at_once() {
    let filters = [
        "**".repeat(40) + "x",
        "*".repeat(5000) + "x",
        "*e".repeat(30) + "x",
        "**.".repeat(30) + "**x",
        format!("{};", "a".repeat(60_000)),
        "!**;".repeat(10_000),
    ];
    within(
        std::time::Duration::from_mins(1),
        "hostile filters",
        move || {
            for text in &filters {
                let f = NameFilter::parse(text);
                for name in event_names() {
                    let _ = f.accepts(name);
                }
                check_filter(text).unwrap_or_else(|e| panic!("{e}"));
            }
        },
    );
    assert!(!NameFilter::parse(&("**".repeat(40) + "x")).accepts("monitor.kaspar.decision"));
    assert!(NameFilter::parse(&("**".repeat(40) + "n")).accepts("monitor.kaspar.decision"));
    assert!(NameFilter::parse("*.*.*").accepts("monitor.kaspar.trial"));
    assert!(!NameFilter::parse("*.*").accepts("monitor.kaspar.trial"));
}

// ---- the questionnaire file and the side files of a recording (its review notes and its children's answers)

/// `bytes` written to `name` in a fresh folder.
fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

/// A questionnaire file gives a checked questionnaire, or an error that names the file and says what is
/// wrong in at most a few lines.
fn check_questionnaire(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (_dir, path) = file("q.ron", bytes);
    match Questionnaire::load(&path) {
        Ok(q) => prop_assert!(q.validate().is_ok()),
        Err(e) => {
            let m = clear(&e)?;
            prop_assert!(m.contains("q.ron"), "{m}");
        }
    }
    Ok(())
}

/// A side file gives its entries and a warning for each line it cannot read, naming the file and the line
/// and quoting at most an excerpt; never more entries and warnings than it has lines.
fn check_side_file(bytes: &[u8]) -> Result<(usize, usize), TestCaseError> {
    let (_dir, path) = file("S1.notes.ron", bytes);
    let lines = bytes
        .split(|b| *b == b'\n')
        .filter(|l| !String::from_utf8_lossy(l).trim().is_empty())
        .count();
    let notes = SideNotes::load(&path);
    std::fs::rename(&path, path.with_file_name("S1.answers.ron")).unwrap();
    let answers = Answers::load(&path.with_file_name("S1.answers.ron"));
    let (notes, answers) = match (notes, answers) {
        (Ok(n), Ok(a)) => (n, a),
        (Err(e), _) | (_, Err(e)) => {
            // only a file that is no text of this kind (too big) is refused whole
            let m = clear(&e)?;
            prop_assert!(m.contains("at most"), "{m}");
            return Ok((0, 0));
        }
    };
    for (entries, warnings, name) in [
        (notes.notes.len(), &notes.warnings, "S1.notes.ron"),
        (answers.answers.len(), &answers.warnings, "S1.answers.ron"),
    ] {
        prop_assert!(
            entries + warnings.len() <= lines,
            "{entries} + {warnings:?} of {lines} lines"
        );
        for w in warnings {
            prop_assert!(w.contains(name) && w.contains(" line "), "{w}");
            prop_assert!(w.len() <= MAX_MESSAGE, "a warning of {} bytes", w.len());
        }
    }
    Ok((notes.notes.len(), answers.answers.len()))
}

const NOTE: &[u8] = br#"(t_us: 5000000, bookmark: false, text: "child looks away")"#;
const ANSWER: &[u8] =
    br#"(child: "C1", item: "friend_or_toy", phase: Pre, value: Some(0), time: "2026-12-15T10:00:00Z")"#;

proptest! {
    #![proptest_config(file_config())]

    /// Questionnaire files (`--questionnaire FILE`), damaged or random.
    #[test]
    fn questionnaire_files_load_or_fail_clearly(
        bytes in prop_oneof![mutated(include_bytes!("data/questionnaire.ron")), bytes()],
    ) {
        check_questionnaire(&bytes)?;
    }

    /// Side files (`X.notes.ron`, `X.answers.ron`) with a damaged line between two whole ones: the whole
    /// lines are read whatever the damage did to the line between (a line the damage split or joined with
    /// its neighbours costs at most those), and random bytes give warnings, not a refusal.
    #[test]
    fn side_files_read_every_whole_line_and_warn_for_the_rest(
        damaged in prop_oneof![mutated(NOTE), mutated(ANSWER), bytes()],
        note in any::<bool>(),
    ) {
        let whole = if note { NOTE } else { ANSWER };
        let mut bytes = whole.to_vec();
        bytes.push(b'\n');
        bytes.extend(damaged.iter().filter(|b| **b != b'\n'));
        bytes.push(b'\n');
        bytes.extend_from_slice(whole);
        let (notes, answers) = check_side_file(&bytes)?;
        let read = if note { notes } else { answers };
        prop_assert!(read >= 2, "{read} of the two whole lines read from {:?}", String::from_utf8_lossy(&bytes));
        check_side_file(&damaged)?;
    }
}

/// Hostile and oversized questionnaires: cut at every byte, nested past any depth, a key of megabytes, over
/// the size any text of the kind may have, thousands of items (checked at once: each key against the keys
/// before it by a hash, not by a scan), a folder and a device.
#[test]
fn hostile_questionnaires_fail_clearly() {
    let run = |r: Result<(), TestCaseError>| r.unwrap_or_else(|e| panic!("{e}"));
    let valid = include_bytes!("data/questionnaire.ron");
    for cut in 0..valid.len() {
        run(check_questionnaire(&valid[..cut]));
    }
    let item = |key: &str| {
        format!(r#"(key: "{key}", text: "?", kind: Choice(options: ["a", "b"]), asked: Both),"#)
    };
    let long_key = format!(
        "(items: [{}{}])",
        item(&"k".repeat(3 << 20)),
        item(&"k".repeat(3 << 20))
    );
    let many: String = (0..100_000).map(|i| item(&format!("k{i}"))).collect();
    let many_twice = format!("(items: [{many}{}])", item("k7"));
    let many = format!("(items: [{many}])");
    let deep = "(items: [".to_string() + &"[".repeat(100_000);
    let too_big = vec![b' '; (8 << 20) + 1];
    for bytes in [
        long_key.as_bytes(),
        many_twice.as_bytes(),
        deep.as_bytes(),
        &too_big,
        b"\xff\xfe(items: [])",
        b"(items: [])",
    ] {
        run(check_questionnaire(bytes));
    }
    let (_dir, path) = file("q.ron", long_key.as_bytes());
    let e = kaspar_teach::files::chain(&Questionnaire::load(&path).unwrap_err());
    assert!(e.contains("is there twice"), "{}", &e[..200]);
    let (_dir, path) = file("q.ron", many_twice.as_bytes());
    let e = within(
        std::time::Duration::from_mins(1),
        "100 000 items",
        move || kaspar_teach::files::chain(&Questionnaire::load(&path).unwrap_err()),
    );
    assert!(e.contains("item \"k7\": is there twice"), "{e}");
    let (_dir, path) = file("q.ron", many.as_bytes());
    let q = within(
        std::time::Duration::from_mins(1),
        "100 000 items",
        move || Questionnaire::load(&path).unwrap(),
    );
    assert_eq!(q.items.len(), 100_000);
    let (_dir, path) = file("q.ron", &too_big);
    let e = kaspar_teach::files::chain(&Questionnaire::load(&path).unwrap_err());
    assert!(e.contains("at most 8388608"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let e = kaspar_teach::files::chain(&Questionnaire::load(dir.path()).unwrap_err());
    assert!(e.contains("it is a folder"), "{e}");
    let device = dir.path().join("zero.ron");
    std::os::unix::fs::symlink("/dev/zero", &device).unwrap();
    let e = kaspar_teach::files::chain(&Questionnaire::load(&device).unwrap_err());
    assert!(e.contains("not a regular file"), "{e}");
}

/// Hostile and oversized side files: a line of megabytes, a line nested past any depth, NUL bytes, Windows
/// line ends, a byte-order mark, lines cut at every byte, a file over the size any text of the kind may
/// have, and a device in place of the file.
#[test]
fn hostile_side_files_fail_clearly() {
    let run = |r: Result<(usize, usize), TestCaseError>| r.unwrap_or_else(|e| panic!("{e}"));
    for whole in [NOTE, ANSWER] {
        for cut in 0..whole.len() {
            run(check_side_file(&whole[..cut]));
        }
    }
    let long_line = format!(
        "(t_us: 1, bookmark: false, text: \"{}\"\n",
        "x".repeat(7 << 20)
    );
    let deep = "(".repeat(100_000) + "\n";
    let mut crlf = NOTE.to_vec();
    crlf.extend_from_slice(b"\r\n");
    crlf.extend_from_slice(ANSWER);
    crlf.extend_from_slice(b"\r\n");
    let mut bom = "\u{feff}".as_bytes().to_vec();
    bom.extend_from_slice(ANSWER);
    for bytes in [
        long_line.as_bytes(),
        deep.as_bytes(),
        b"\0\0\0\n\0",
        &crlf,
        &bom,
    ] {
        run(check_side_file(bytes));
    }
    assert_eq!(
        run(check_side_file(&crlf)),
        (1, 1),
        "a line end of \\r\\n reads as \\n"
    );
    assert_eq!(
        run(check_side_file(&bom)),
        (0, 1),
        "a byte-order mark is not part of the first line"
    );
    let (_dir, path) = file("S1.notes.ron", long_line.as_bytes());
    let notes = SideNotes::load(&path).unwrap();
    assert_eq!(notes.warnings.len(), 1);
    assert!(
        notes.warnings[0].contains("S1.notes.ron line 1: "),
        "{}",
        &notes.warnings[0][..200]
    );
    let (_dir, path) = file("S1.answers.ron", &vec![b'\n'; (8 << 20) + 1]);
    let e = kaspar_teach::files::chain(&Answers::load(&path).unwrap_err());
    assert!(
        e.contains("S1.answers.ron") && e.contains("at most 8388608"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let device = dir.path().join("S1.notes.ron");
    std::os::unix::fs::symlink("/dev/zero", &device).unwrap();
    let e = kaspar_teach::files::chain(&SideNotes::load(&device).unwrap_err());
    assert!(e.contains("not a regular file"), "{e}");
}

/// The guide's table of inputs per run (Reliability) gives the counts these tests use, row by row.
#[test]
fn the_guide_gives_each_parsers_count() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("docs/guide/src/reliability.md")).unwrap();
    let reader = std::fs::read_to_string(root.join("src/iristk/reader.rs")).unwrap();
    let framing: u32 = reader
        .split_once("cases: ")
        .and_then(|(_, rest)| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .expect("the framing test's count of cases");
    let rows = [
        ("packet decoders", CASES),
        ("the simulated servos", CASES),
        ("the HID report parser", CASES),
        ("the configuration, body, script", CASES),
        ("broker's header lines", CASES),
        ("events' JSON bodies", CASES),
        ("subscription filters", CASES),
        ("framing of messages", framing),
        ("the timeline reader |", FILE_CASES),
        ("the questionnaire file", FILE_CASES),
        ("side files", FILE_CASES),
    ];
    let table: Vec<&str> = readme
        .lines()
        .skip_while(|l| *l != "| parser | inputs per run |")
        .take_while(|l| l.starts_with('|'))
        .collect();
    assert_eq!(table.len(), rows.len() + 2, "{table:?}");
    for (name, count) in rows {
        let row = table
            .iter()
            .find(|l| l.contains(name))
            .unwrap_or_else(|| panic!("no row for {name}"));
        assert!(row.ends_with(&format!("| {count} |")), "{row}: {count}");
    }
}
