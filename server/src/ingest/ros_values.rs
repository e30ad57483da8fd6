//! Numeric values out of decoded ROS 2 messages, for streams: the leaves of a message (or of
//! one of its fields) in order, named by their path (`force.x`, `fingers[0].position`), with
//! the lengths of its arrays, so that a topic whose layout changes between messages is seen.

use super::cdr::Value;
use super::ros_topics::Role;

/// The numeric leaves of one message.
#[derive(Debug, Default)]
pub struct Leaves {
    /// Channel names, when asked for (the first message of a topic).
    pub names: Option<Vec<String>>,
    /// The values, in order.
    pub values: Vec<f64>,
    /// Whether any leaf needs float64 to be held exactly.
    pub f64: bool,
    /// The length of every array met, in order: equal layouts have equal shapes.
    pub shape: Vec<usize>,
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() { name.to_owned() } else { format!("{prefix}.{name}") }
}

/// Walks `v`, skipping `header` fields (time, not data) and, for `sensor_msgs/Imu`, the
/// covariance matrices; strings are not values.
fn walk(v: &Value<'_, '_>, prefix: &str, imu: bool, out: &mut Leaves) {
    match v {
        Value::Num(x, p) => {
            out.values.push(*x);
            out.f64 |= !p.fits_f32();
            if let Some(names) = out.names.as_mut() {
                names.push(prefix.to_owned());
            }
        }
        Value::Str(_) => {}
        Value::Bytes(b) => {
            out.shape.push(b.len());
            out.values.extend(b.iter().map(|x| f64::from(*x)));
            if let Some(names) = out.names.as_mut() {
                names.extend((0..b.len()).map(|i| format!("{prefix}[{i}]")));
            }
        }
        Value::List(items) => {
            out.shape.push(items.len());
            for (i, item) in items.iter().enumerate() {
                walk(item, &format!("{prefix}[{i}]"), imu, out);
            }
        }
        Value::Msg(fields) => {
            for (name, value) in fields {
                let time = *name == "header" && matches!(value, Value::Msg(_));
                if time || (imu && name.ends_with("_covariance")) {
                    continue;
                }
                walk(value, &join(prefix, name), imu, out);
            }
        }
    }
}

/// The stream values of a message of `role` (not images or joint states): a WrenchStamped's
/// `wrench`, a MultiArray's `data`, an Imu without covariances, any other message whole.
pub fn leaves(v: &Value<'_, '_>, role: Role, with_names: bool) -> Leaves {
    let mut out = Leaves { names: with_names.then(Vec::new), ..Leaves::default() };
    match role {
        Role::Wrench => {
            if let Some(w) = v.get("wrench") {
                walk(w, "", false, &mut out);
            }
        }
        Role::Array => {
            if let Some(d) = v.get("data") {
                walk(d, "data", false, &mut out);
            }
        }
        Role::Imu => walk(v, "", true, &mut out),
        _ => walk(v, "", false, &mut out),
    }
    out
}

/// A JointState field (`position`, …) as numbers; `None` when it is not a float64 sequence.
pub fn numbers(v: &Value<'_, '_>, field: &str) -> Option<Vec<f64>> {
    match v.get(field)? {
        Value::List(items) => items.iter().map(Value::num).collect(),
        _ => None,
    }
}

/// A JointState's `name` list.
pub fn strings(v: &Value<'_, '_>, field: &str) -> Option<Vec<String>> {
    match v.get(field)? {
        Value::List(items) => items.iter().map(|s| s.str().map(str::to_owned)).collect(),
        _ => None,
    }
}

/// A message's `header.stamp` in ns, when it has a header.
pub fn stamp(v: &Value<'_, '_>) -> Option<i64> {
    let sec = v.at("header.stamp.sec").and_then(Value::num)?;
    let nsec = v.at("header.stamp.nanosec").and_then(Value::num)?;
    #[expect(clippy::cast_possible_truncation, reason = "int32 seconds and uint32 nanoseconds")]
    Some((sec as i64).saturating_mul(1_000_000_000).saturating_add(nsec as i64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::ros_msg::Prim;

    #[test]
    fn leaves_skip_headers_strings_and_covariances() {
        let header = Value::Msg(vec![("stamp", Value::Msg(vec![("sec", Value::Num(1.0, Prim::I32))]))]);
        let v = Value::Msg(vec![
            ("header", header),
            ("label", Value::Str("x".into())),
            ("w", Value::Num(0.5, Prim::F32)),
            ("flags", Value::Bytes(&[1, 2])),
            ("pts", Value::List(vec![Value::Msg(vec![("x", Value::Num(2.0, Prim::F64))])])),
            ("a_covariance", Value::List(vec![Value::Num(9.0, Prim::F64)])),
        ]);
        let l = leaves(&v, Role::Generic, true);
        assert_eq!(l.names.as_deref().expect("names"), ["w", "flags[0]", "flags[1]", "pts[0].x", "a_covariance[0]"]);
        assert_eq!(l.values, [0.5, 1.0, 2.0, 2.0, 9.0]);
        assert!(l.f64);
        assert_eq!(l.shape, [2, 1, 1]);
        assert_eq!(leaves(&v, Role::Imu, false).values, [0.5, 1.0, 2.0, 2.0], "Imu covariances are left out");
        assert_eq!(stamp(&v), None, "no nanosec");
    }
}
