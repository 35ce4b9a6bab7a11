//! The simulated children's answer to a guess, with their configured mistakes (shared by the Monte Carlo and
//! the sessions' simulated children, so that both draw the same answers for a seed).

use crate::game::Feedback;

/// The children's answer to a guess, with their configured mistakes: one uniform draw per answer.
#[inline]
pub fn answer<R: rand::Rng + ?Sized>(
    guess_is_right: bool,
    false_positive: f64,
    false_negative: f64,
    rng: &mut R,
) -> Feedback {
    let u = crate::rng::uniform_f64(rng);
    match (guess_is_right, u) {
        (true, u) if u < false_negative => Feedback::Red,
        (true, _) => Feedback::Green,
        (false, u) if u < false_positive => Feedback::Green,
        (false, _) => Feedback::Red,
    }
}
