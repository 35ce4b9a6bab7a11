//! A body file's named maps read with each name once: a pose, a gesture, or a joint of a pose given twice is
//! refused where the second one stands (serde's maps keep the last one silently, and the file's author
//! would never learn which of the two Kaspar plays).

use std::collections::BTreeMap;
use std::fmt;
use std::marker::PhantomData;

use serde::de::{Deserialize, Deserializer, Error, MapAccess, Visitor};

use super::{GestureStep, Pose};

struct Once<V> {
    what: &'static str,
    value: PhantomData<V>,
}

impl<'de, V: Deserialize<'de>> Visitor<'de> for Once<V> {
    type Value = BTreeMap<String, V>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a map of {}s by name", self.what)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = BTreeMap::new();
        while let Some(name) = map.next_key::<String>()? {
            if out.contains_key(&name) {
                return Err(A::Error::custom(format!(
                    "the {} {:?} is given twice (each name once: which one would Kaspar play?)",
                    self.what,
                    crate::files::excerpt(&name, 40)
                )));
            }
            let value = map.next_value()?;
            out.insert(name, value);
        }
        Ok(out)
    }
}

fn once<'de, D: Deserializer<'de>, V: Deserialize<'de>>(
    d: D,
    what: &'static str,
) -> Result<BTreeMap<String, V>, D::Error> {
    d.deserialize_map(Once {
        what,
        value: PhantomData,
    })
}

/// A pose whose joints are each given once.
struct JointsOnce(Pose);

impl<'de> Deserialize<'de> for JointsOnce {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        once(d, "joint").map(JointsOnce)
    }
}

/// The body's poses: each name once, each pose's joints once.
pub(super) fn poses<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, Pose>, D::Error> {
    let poses: BTreeMap<String, JointsOnce> = once(d, "pose")?;
    Ok(poses.into_iter().map(|(name, p)| (name, p.0)).collect())
}

/// The body's gestures: each name once.
pub(super) fn gestures<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, Vec<GestureStep>>, D::Error> {
    once(d, "gesture")
}
