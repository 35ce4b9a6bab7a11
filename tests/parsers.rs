//! Every parser of outside input, fed random bytes and random mutations of valid inputs a few thousand times
//! on the stable toolchain (the same parsers have `cargo fuzz` targets under fuzz/ for longer runs): none may
//! panic, hang or claim more bytes than it was given, and the decoders must find a valid packet again after
//! garbage. Inputs that once broke a parser are kept under tests/data/fuzz/ and replayed here.

use std::path::Path;

use kaspar_teach::buttons::keymap::KeyMap;
use kaspar_teach::buttons::{
    BoxMapping, BoxRegistry, learn_mapping, learn_stop_switch, parse_report,
};
use kaspar_teach::config::Config;
use kaspar_teach::robot::body::BodyConfig;
use kaspar_teach::robot::{dynamixel, herkulex, maestro};
use kaspar_teach::run::driver::Script;
use proptest::prelude::*;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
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
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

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
