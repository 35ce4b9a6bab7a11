//! A gesture's keyframes as the robot will play them: when each move starts, how long it takes (no joint
//! faster than its limit: a keyframe that asks for more is slowed down, and says which joint), and each
//! joint's curve. The same rule as the robot's timed command, computed without a robot, for the Body panel's
//! timeline before anything moves.

use std::collections::BTreeMap;

use super::{BodyConfig, GestureStep, Pose};

/// A joint a keyframe asked to move faster than its limit: it moved at the limit instead.
#[derive(Debug, Clone, PartialEq)]
pub struct Slowed {
    pub joint: String,
    pub wanted_deg_s: f64,
    pub limit_deg_s: f64,
}

/// One keyframe's timing.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyframeTiming {
    /// When its move begins, seconds from the gesture's start.
    pub start_s: f64,
    /// How long its move takes (at least what it asked, more where a joint's limit slows it).
    pub move_s: f64,
    pub hold_s: f64,
    /// The joints that would have needed more than their limit to arrive in the time asked.
    pub slowed: Vec<Slowed>,
}

/// A gesture's plan: each keyframe's timing and, per joint it moves, its curve (seconds, degrees).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GesturePlan {
    pub keyframes: Vec<KeyframeTiming>,
    pub curves: BTreeMap<String, Vec<[f64; 2]>>,
    pub total_s: f64,
}

/// Plans `steps` from the joints' positions `from` (degrees, by joint index), with the poses of `poses`
/// (the panel's, falling back on the body's).
pub fn plan(
    body: &BodyConfig,
    poses: &BTreeMap<String, Pose>,
    steps: &[GestureStep],
    from: &[f64],
) -> GesturePlan {
    let mut at: Vec<f64> = body
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| from.get(j).copied().unwrap_or(joint.rest_deg))
        .collect();
    let mut out = GesturePlan::default();
    let mut t = 0.0;
    for step in steps {
        let pose = poses.get(&step.pose).or_else(|| body.poses.get(&step.pose));
        let mut move_s = step.move_s.unwrap_or(0.0).max(0.0);
        let mut slowed = Vec::new();
        let mut moves = Vec::new();
        for (name, target) in pose.into_iter().flatten() {
            let Some(j) = body.joint_index(name) else {
                continue;
            };
            let joint = &body.joints[j];
            let to = target.clamp(joint.min_deg, joint.max_deg);
            let distance = (to - at[j]).abs();
            let at_limit = distance / joint.speed_limit_deg_s;
            let took = match step.move_s {
                Some(asked) if asked > 0.0 => {
                    if at_limit > asked {
                        slowed.push(Slowed {
                            joint: name.clone(),
                            wanted_deg_s: distance / asked,
                            limit_deg_s: joint.speed_limit_deg_s,
                        });
                    }
                    at_limit.max(asked)
                }
                _ => at_limit,
            };
            move_s = move_s.max(took);
            moves.push((name.clone(), j, to, took));
        }
        for (name, j, to, took) in moves {
            let curve = out.curves.entry(name).or_default();
            curve.push([t, at[j]]);
            curve.push([t + took, to]);
            at[j] = to;
        }
        out.keyframes.push(KeyframeTiming {
            start_s: t,
            move_s,
            hold_s: step.hold_s,
            slowed,
        });
        t += move_s + step.hold_s;
    }
    out.total_s = t;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(pose: &str, move_s: Option<f64>, hold_s: f64) -> GestureStep {
        GestureStep {
            pose: pose.into(),
            move_s,
            hold_s,
        }
    }

    #[test]
    fn a_keyframe_faster_than_a_limit_is_slowed_to_it_and_says_which_joint() {
        let body = BodyConfig::kaspar_1c().unwrap();
        let j = body.joint_index("ARM_R_1").unwrap();
        let limit = body.joints[j].speed_limit_deg_s;
        let mut poses = BTreeMap::new();
        let rest = body.joints[j].rest_deg;
        let far = (rest + 40.0).min(body.joints[j].max_deg);
        poses.insert("up".to_string(), Pose::from([("ARM_R_1".to_string(), far)]));
        poses.insert(
            "down".to_string(),
            Pose::from([("ARM_R_1".to_string(), rest)]),
        );
        let from: Vec<f64> = body.joints.iter().map(|j| j.rest_deg).collect();
        // slow enough, then far too fast
        let slow = (far - rest) / limit * 2.0;
        let steps = [step("up", Some(slow), 0.5), step("down", Some(0.01), 0.0)];
        let p = plan(&body, &poses, &steps, &from);
        assert!(p.keyframes[0].slowed.is_empty());
        assert!((p.keyframes[0].move_s - slow).abs() < 1e-9);
        assert_eq!(p.keyframes[1].slowed.len(), 1);
        assert_eq!(p.keyframes[1].slowed[0].joint, "ARM_R_1");
        let at_limit = (far - rest) / limit;
        assert!((p.keyframes[1].move_s - at_limit).abs() < 1e-9);
        assert!((p.keyframes[1].start_s - (slow + 0.5)).abs() < 1e-9);
        assert_eq!(p.curves["ARM_R_1"].len(), 4);
        assert!((p.total_s - (slow + 0.5 + at_limit)).abs() < 1e-9);
    }
}
