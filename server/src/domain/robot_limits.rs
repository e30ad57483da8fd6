//! Joint limits a project configures per robot (issue 11: "joint limits: margin to the limits
//! the file carries … or that the project configures per robot"). The `joint_limit` check reads
//! them for a `joint_position` stream whose file carries no limits: **the file's limits win**,
//! because they are the recorded robot's own; the project's fill in where a format carries none
//! (ALOHA, LeRobot, ROS bags).
//!
//! An episode's robot is its description's `robot` (from the file); the entry named `*` is for
//! every robot without an entry of its own (and for episodes that name no robot). Joints are
//! matched by name to the stream's channel names.

use super::FieldError;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The entry that applies to every robot without one of its own.
pub const ANY_ROBOT: &str = "*";
/// Robots one project configures, at most.
pub const MAX_ROBOTS: usize = 100;
/// Joints of one robot, at most.
pub const MAX_JOINTS: usize = 64;

/// One joint's limits, radians (or the joint's own unit, as its stream records it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct JointLimit {
    /// The joint: a channel name of the robot's `joint_position` stream.
    pub name: String,
    pub lower: f64,
    pub upper: f64,
}

/// One robot's joint limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotLimits {
    /// The episodes' `robot`, or `*` for any other.
    pub robot: String,
    pub joints: Vec<JointLimit>,
}

fn bad(field: String, message: impl Into<String>) -> FieldError {
    FieldError { field: field.into(), message: message.into() }
}

fn check_name(field: String, name: &str, what: &str) -> Result<(), FieldError> {
    let n = name.chars().count();
    if name.trim().is_empty() || n > 100 || name.chars().any(char::is_control) || name.trim() != name {
        return Err(bad(field, format!("{what} must be 1 to 100 characters without surrounding spaces: {name:?}")));
    }
    Ok(())
}

/// Checks a project's whole set: names present and unique, every joint's limits finite with
/// lower < upper. Each error names its field (`robots[1].joints[3].upper`) and the joint.
pub fn validate(robots: &[RobotLimits]) -> Result<(), FieldError> {
    if robots.len() > MAX_ROBOTS {
        return Err(bad("robots".into(), format!("at most {MAX_ROBOTS} robots")));
    }
    for (i, r) in robots.iter().enumerate() {
        check_name(format!("robots[{i}].robot"), &r.robot, "a robot's name")?;
        if robots[..i].iter().any(|o| o.robot == r.robot) {
            return Err(bad(format!("robots[{i}].robot"), format!("robot {:?} is listed twice", r.robot)));
        }
        if r.joints.is_empty() || r.joints.len() > MAX_JOINTS {
            return Err(bad(
                format!("robots[{i}].joints"),
                format!("1 to {MAX_JOINTS} joints for robot {:?}", r.robot),
            ));
        }
        for (j, joint) in r.joints.iter().enumerate() {
            let at = format!("robots[{i}].joints[{j}]");
            check_name(format!("{at}.name"), &joint.name, "a joint's name")?;
            if r.joints[..j].iter().any(|o| o.name == joint.name) {
                return Err(bad(
                    format!("{at}.name"),
                    format!("joint {:?} of robot {:?} is listed twice", joint.name, r.robot),
                ));
            }
            for (field, v) in [("lower", joint.lower), ("upper", joint.upper)] {
                if !v.is_finite() || v.abs() > 1e6 {
                    return Err(bad(
                        format!("{at}.{field}"),
                        format!("joint {:?}: {field} must be a finite number", joint.name),
                    ));
                }
            }
            if joint.lower >= joint.upper {
                return Err(bad(
                    format!("{at}.upper"),
                    format!("joint {:?}: upper ({}) must be above lower ({})", joint.name, joint.upper, joint.lower),
                ));
            }
        }
    }
    Ok(())
}

/// The entry for an episode of `robot`: its own, else the `*` one.
pub fn for_robot<'a>(robots: &'a [RobotLimits], robot: Option<&str>) -> Option<&'a RobotLimits> {
    robot
        .and_then(|name| robots.iter().find(|r| r.robot == name))
        .or_else(|| robots.iter().find(|r| r.robot == ANY_ROBOT))
}

impl RobotLimits {
    /// Lower and upper limits per channel of a stream with `channels`, NaN for a channel the
    /// entry does not configure (the check skips it); `None` when it configures none of them.
    pub fn for_channels(&self, channels: &[String]) -> Option<(Vec<f64>, Vec<f64>)> {
        let found: Vec<Option<&JointLimit>> =
            channels.iter().map(|c| self.joints.iter().find(|j| &j.name == c)).collect();
        if found.iter().all(Option::is_none) {
            return None;
        }
        Some(
            found
                .iter()
                .map(|j| j.map_or(f64::NAN, |j| j.lower))
                .zip(found.iter().map(|j| j.map_or(f64::NAN, |j| j.upper)))
                .unzip(),
        )
    }
}

/// Parses the project page's form: one joint per line, `robot joint lower upper` separated by
/// spaces (blank lines and lines starting with `#` skipped), robots in order of appearance.
/// An error names the line and the field.
pub fn parse_lines(text: &str) -> Result<Vec<RobotLimits>, FieldError> {
    let mut robots: Vec<RobotLimits> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.split_whitespace().collect();
        let at = |what: &str| format!("limits (line {}): {what}", n + 1);
        let [robot, joint, lower, upper] = parts[..] else {
            return Err(bad("limits".into(), at(&format!("expected `robot joint lower upper`, got {line:?}"))));
        };
        let number = |field: &str, v: &str| {
            v.parse::<f64>()
                .map_err(|_| bad("limits".into(), at(&format!("joint {joint:?}: {field} {v:?} is not a number"))))
        };
        let limit =
            JointLimit { name: joint.to_owned(), lower: number("lower", lower)?, upper: number("upper", upper)? };
        match robots.iter_mut().find(|r| r.robot == robot) {
            Some(r) => r.joints.push(limit),
            None => robots.push(RobotLimits { robot: robot.to_owned(), joints: vec![limit] }),
        }
    }
    Ok(robots)
}

/// The form's text for `robots` (what [`parse_lines`] reads back).
pub fn to_lines(robots: &[RobotLimits]) -> String {
    robots
        .iter()
        .flat_map(|r| r.joints.iter().map(move |j| format!("{} {} {} {}\n", r.robot, j.name, j.lower, j.upper)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(name: &str, joints: &[(&str, f64, f64)]) -> RobotLimits {
        RobotLimits {
            robot: name.into(),
            joints: joints.iter().map(|&(n, lower, upper)| JointLimit { name: n.into(), lower, upper }).collect(),
        }
    }

    #[test]
    fn errors_name_the_field_and_the_joint() {
        let err = |r: Vec<RobotLimits>| validate(&r).expect_err("refused");
        let e = err(vec![robot("panda", &[("j1", -1.0, 1.0), ("j2", 2.0, 1.0)])]);
        assert_eq!(e.field, "robots[0].joints[1].upper");
        assert!(e.message.contains("\"j2\""), "{e}");
        let e = err(vec![robot("panda", &[("j1", f64::NAN, 1.0)])]);
        assert_eq!(e.field, "robots[0].joints[0].lower");
        assert_eq!(err(vec![robot("a", &[("j", 0.0, 1.0)]), robot("a", &[("j", 0.0, 1.0)])]).field, "robots[1].robot");
        assert_eq!(err(vec![robot("a", &[("j", 0.0, 1.0), ("j", 0.0, 2.0)])]).field, "robots[0].joints[1].name");
        assert_eq!(err(vec![robot(" ", &[("j", 0.0, 1.0)])]).field, "robots[0].robot");
        assert_eq!(err(vec![robot("a", &[])]).field, "robots[0].joints");
        assert!(validate(&[robot("panda", &[("j1", -2.9, 2.9)]), robot("*", &[("j1", -1.0, 1.0)])]).is_ok());
    }

    #[test]
    fn the_robot_s_own_entry_else_the_wildcard() {
        let set = [robot("*", &[("j1", -1.0, 1.0)]), robot("panda", &[("j1", -2.0, 2.0)])];
        assert_eq!(for_robot(&set, Some("panda")).map(|r| r.robot.as_str()), Some("panda"));
        assert_eq!(for_robot(&set, Some("ur5")).map(|r| r.robot.as_str()), Some("*"));
        assert_eq!(for_robot(&set, None).map(|r| r.robot.as_str()), Some("*"));
        assert!(for_robot(&set[1..], None).is_none());
        let chans: Vec<String> = ["j0", "j1"].iter().map(|s| (*s).to_owned()).collect();
        let (lo, hi) = set[1].for_channels(&chans).expect("j1 configured");
        assert!(lo[0].is_nan() && hi[0].is_nan());
        assert_eq!((lo[1], hi[1]), (-2.0, 2.0));
        assert!(set[1].for_channels(&["x".to_owned()]).is_none());
    }

    #[test]
    fn lines_round_trip_and_bad_lines_name_their_number() {
        let text = "# robot joint lower upper\npanda j1 -2.9 2.9\n\npanda j2 -1.76 1.76\n* j1 -1 1\n";
        let robots = parse_lines(text).expect("parsed");
        assert_eq!(
            robots,
            vec![robot("panda", &[("j1", -2.9, 2.9), ("j2", -1.76, 1.76)]), robot("*", &[("j1", -1.0, 1.0)])]
        );
        assert_eq!(parse_lines(&to_lines(&robots)).expect("again"), robots);
        let e = parse_lines("panda j1 -2.9\n").expect_err("three fields");
        assert!(e.message.contains("line 1"), "{e}");
        let e = parse_lines("\npanda j3 low 1\n").expect_err("not a number");
        assert!(e.message.contains("line 2") && e.message.contains("\"j3\"") && e.message.contains("lower"), "{e}");
    }
}
