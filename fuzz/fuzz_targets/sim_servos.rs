#![no_main]
//! Fuzz target: the simulated servos' side of the three protocols (see tests/parsers.rs for the same on
//! stable). The first byte picks the bus, the second the size of the pieces the rest arrives in.

use std::sync::OnceLock;

use kaspar_teach::robot::body::{BodyConfig, ServoModel};
use kaspar_teach::robot::sim::SimBus;
use kaspar_teach::robot::Protocol;

fn bodies() -> &'static [(BodyConfig, usize)] {
    static B: OnceLock<Vec<(BodyConfig, usize)>> = OnceLock::new();
    B.get_or_init(|| {
        let one = BodyConfig::kaspar_1c().unwrap();
        let three = BodyConfig::kaspar_3().unwrap();
        let mut two = one.clone();
        two.buses[0].protocol = Protocol::Dynamixel2;
        for j in &mut two.joints {
            j.model = ServoModel::Xm430;
        }
        vec![(one, 0), (two, 0), (three.clone(), 0), (three, 1)]
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let [pick, piece, rest @ ..] = data else {
        return;
    };
    let (body, bus) = &bodies()[*pick as usize % bodies().len()];
    let mut sim = SimBus::model(body, *bus);
    for chunk in rest.chunks((*piece as usize).max(1)) {
        let _ = sim.answer(chunk);
    }
});
