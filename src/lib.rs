//! kaspar-teach: the operator console for the humanoid robot Kaspar in the "children teach the robot" game.
//!
//! The learner, the game protocol and the session logic are plain Rust with no window, no hardware and no
//! wall clock: time and randomness are passed in. Hardware sits behind the narrow traits of
//! [`session::parts`].

pub mod align;
pub mod audio;
pub mod body;
pub mod bounds;
pub mod buttons;
pub mod config;
pub mod exit;
pub mod files;
pub mod game;
pub mod iristk;
pub mod learner;
pub mod media;
pub mod montecarlo;
pub mod places;
pub mod planning;
pub mod questionnaire;
pub mod review;
pub mod rng;
pub mod robot;
pub mod run;
pub mod session;
pub mod stats;
pub mod stop;
pub mod study;
pub mod svg;
pub mod timeline;
pub mod ui;
pub mod view;
