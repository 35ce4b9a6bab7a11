//! A body file saved from the Body panel is written whole: a process killed with SIGKILL at any moment of
//! its saves leaves the old file or the new one, each a body that loads, never a torn one.

use std::time::{Duration, Instant};

use kaspar_teach::robot::BodyConfig;
use kaspar_teach::robot::body::GestureStep;
use kaspar_teach::robot::body::save::BodyFile;

const CHILD: &str = "KASPAR_TEACH_SAVING_CHILD";

/// The child's part: saves the body again and again, with and without a gesture, until it is killed.
#[test]
fn saving_child() {
    let Some(path) = std::env::var_os(CHILD) else {
        return;
    };
    let (mut file, body) = BodyFile::open(std::path::Path::new(&path)).unwrap();
    let mut gestures = body.gestures.clone();
    for i in 0u64.. {
        if i % 2 == 0 {
            gestures.insert(
                "bow".into(),
                vec![GestureStep {
                    pose: "nod_down".into(),
                    move_s: Some(1.0 + (i % 7) as f64),
                    hold_s: 0.5,
                }],
            );
        } else {
            gestures.remove("bow");
        }
        file.save(&body.poses, &gestures).unwrap();
    }
}

#[test]
fn a_save_killed_at_any_moment_leaves_the_old_or_the_new_file_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kaspar.ron");
    std::fs::write(&path, kaspar_teach::robot::body::KASPAR_1C_RON).unwrap();
    let original = BodyConfig::load(&path).unwrap();
    let mut with_bow = 0;
    for round in 0..12u64 {
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "saving_child",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env(CHILD, &path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // let it save for a while, killed at a different moment each round
        let until = Instant::now() + Duration::from_millis(150 + round * 37);
        while Instant::now() < until {
            std::thread::sleep(Duration::from_millis(5));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let body = BodyConfig::load(&path)
            .unwrap_or_else(|e| panic!("round {round}: the body file is torn: {e}"));
        assert_eq!(body.joints, original.joints, "round {round}");
        assert_eq!(body.poses, original.poses, "round {round}");
        with_bow += usize::from(body.gestures.contains_key("bow"));
        let bak = BodyConfig::load(&dir.path().join("kaspar.ron.bak"));
        assert!(bak.is_ok(), "round {round}: the .bak is torn");
    }
    // the kills fell both between saves that added the gesture and saves that took it away
    assert!(
        (1..12).contains(&with_bow),
        "{with_bow} of 12 with the gesture"
    );
}
