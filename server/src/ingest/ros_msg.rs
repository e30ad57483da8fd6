//! ROS 2 message definitions (`ros2msg`, the text an MCAP Schema record carries): the root
//! type's `.msg` text followed by each dependency, every one after a line of `=` and a
//! `MSG: <pkg>/<Type>` line. Parsed into a [`Registry`] the CDR decoder ([`super::cdr`])
//! walks, so messages are decoded from the file's own definitions, custom types included.

use std::collections::HashMap;

/// A primitive ROS 2 type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prim {
    Bool,
    Byte,
    Char,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Str,
    WStr,
}

impl Prim {
    fn parse(name: &str) -> Option<Prim> {
        Some(match name {
            "bool" => Prim::Bool,
            "byte" => Prim::Byte,
            "char" => Prim::Char,
            "int8" => Prim::I8,
            "uint8" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            "string" => Prim::Str,
            "wstring" => Prim::WStr,
            _ => return None,
        })
    }

    /// Size on the wire, bytes (strings: 0, they are length-prefixed).
    pub fn size(self) -> usize {
        match self {
            Prim::Bool | Prim::Byte | Prim::Char | Prim::I8 | Prim::U8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 => 4,
            Prim::I64 | Prim::U64 | Prim::F64 => 8,
            Prim::Str | Prim::WStr => 0,
        }
    }

    /// Whether a float32 holds every value of the type exactly (what a stream may store as f32).
    pub fn fits_f32(self) -> bool {
        matches!(self, Prim::Bool | Prim::Byte | Prim::Char | Prim::I8 | Prim::U8 | Prim::I16 | Prim::U16 | Prim::F32)
    }
}

/// A field's element type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Base {
    Prim(Prim),
    /// A message type, by its normalised name (`std_msgs/Header`).
    Msg(String),
}

/// One, a fixed array, or a (possibly bounded) sequence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arity {
    One,
    Fixed(usize),
    Seq,
}

/// A field of a message definition.
#[derive(Clone, Debug)]
pub struct Field {
    pub name: String,
    pub base: Base,
    pub arity: Arity,
}

/// A struct's extensibility (DDS-XTypes 1.3, 7.2.2.4.4.4.7): what XCDR2 frames it with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ext {
    /// No header: the members as they are.
    Final,
    /// A DHEADER (the byte length) before the members.
    Appendable,
    /// A DHEADER and an EMHEADER before each member.
    Mutable,
}

/// The definitions a schema carries, by normalised name, and the root type.
#[derive(Clone, Debug)]
pub struct Registry {
    /// `pkg/Type` → fields.
    pub defs: HashMap<String, Vec<Field>>,
    /// The extensibility a schema states for a type (only IDL can: `@appendable`, …); the
    /// others take the one the message's XCDR2 encapsulation gives its root.
    pub ext: HashMap<String, Ext>,
    /// The schema's own type.
    pub root: String,
}

/// The definitions ROS 2 treats as built in, used when a schema leaves them out.
const BUILTIN: [(&str, &str); 3] = [
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"),
];

/// Nesting deeper than this is refused (a hostile schema cannot recurse the decoder away).
pub const MAX_DEPTH: usize = 32;

/// `pkg/msg/Type` → `pkg/Type`; a bare `Type` is in `pkg` (or std_msgs for `Header`).
pub fn normalise(name: &str, pkg: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [ty] if *ty == "Header" => "std_msgs/Header".into(),
        [ty] => format!("{pkg}/{ty}"),
        [p, "msg", ty] => format!("{p}/{ty}"),
        _ => name.to_owned(),
    }
}

fn field(line: &str, pkg: &str) -> Result<Option<Field>, String> {
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return Ok(None);
    }
    let mut words = line.split_whitespace();
    let (Some(ty), Some(name)) = (words.next(), words.next()) else {
        return Err(format!("cannot read the field line {line:?}"));
    };
    // `TYPE NAME=VALUE` and `TYPE NAME = VALUE` are constants, not fields.
    if name.contains('=') || words.next().is_some_and(|w| w.starts_with('=')) {
        return Ok(None);
    }
    let (elem, arity) = match ty.find('[') {
        None => (ty, Arity::One),
        Some(i) => {
            let inner = ty[i + 1..].strip_suffix(']').ok_or_else(|| format!("bad array type {ty:?}"))?;
            let arity = if inner.is_empty() || inner.starts_with("<=") {
                Arity::Seq
            } else {
                Arity::Fixed(inner.parse().map_err(|_| format!("bad array length in {ty:?}"))?)
            };
            (&ty[..i], arity)
        }
    };
    // Bounded strings (`string<=10`) are strings on the wire.
    let elem = elem.split("<=").next().unwrap_or(elem);
    let base = match Prim::parse(elem) {
        Some(p) => Base::Prim(p),
        None => Base::Msg(normalise(elem, pkg)),
    };
    Ok(Some(Field { name: name.to_owned(), base, arity }))
}

fn package(name: &str) -> &str {
    name.split('/').next().unwrap_or("")
}

/// Parses a schema's `ros2msg` text for the type `root` (`sensor_msgs/msg/Image`).
pub fn parse(root: &str, text: &str) -> Result<Registry, String> {
    let root = normalise(root, "");
    let mut defs: HashMap<String, Vec<Field>> = HashMap::new();
    let (mut current, mut fields) = (root.clone(), Vec::new());
    for line in text.lines() {
        let trimmed = line.trim();
        if trimmed.len() >= 3 && trimmed.chars().all(|c| c == '=') {
            defs.insert(std::mem::take(&mut current), std::mem::take(&mut fields));
            continue;
        }
        if let Some(name) = trimmed.strip_prefix("MSG:") {
            current = normalise(name.trim(), "");
            continue;
        }
        if let Some(f) = field(line, package(&current))? {
            fields.push(f);
        }
    }
    defs.insert(current, fields);
    defs.remove("");
    finish(defs, HashMap::new(), &root)
}

/// The registry of `defs` (from either schema language) for the type `root`: the built-in
/// types added where the schema leaves them out, every type used defined, no recursion.
pub fn finish(
    mut defs: HashMap<String, Vec<Field>>,
    ext: HashMap<String, Ext>,
    root: &str,
) -> Result<Registry, String> {
    for (name, body) in BUILTIN {
        if !defs.contains_key(name) {
            let parsed: Result<Vec<_>, _> = body.lines().map(|l| field(l, package(name))).collect();
            defs.insert(name.to_owned(), parsed?.into_iter().flatten().collect());
        }
    }
    let reg = Registry { defs, ext, root: root.to_owned() };
    reg.check(&reg.root, 0)?;
    Ok(reg)
}

impl Registry {
    /// The fields of `name`.
    pub fn fields(&self, name: &str) -> Option<&[Field]> {
        self.defs.get(name).map(Vec::as_slice)
    }

    /// Every type used is defined, and nesting stays under [`MAX_DEPTH`] (no recursion).
    fn check(&self, name: &str, depth: usize) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err(format!("types nest deeper than {MAX_DEPTH} levels at {name} (a recursive definition?)"));
        }
        let fields = self.fields(name).ok_or_else(|| format!("the schema does not define {name}"))?;
        for f in fields {
            if let Base::Msg(m) = &f.base {
                self.check(m, depth + 1)?;
            }
        }
        Ok(())
    }

    /// Whether the root type starts with `std_msgs/Header header` (its time is header.stamp).
    pub fn has_header(&self) -> bool {
        self.fields(&self.root).and_then(|f| f.first()).is_some_and(|f| {
            f.name == "header" && f.arity == Arity::One && f.base == Base::Msg("std_msgs/Header".into())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_dependencies_constants_and_arrays() {
        let text = "int16 MODE_OPEN=0\nstd_msgs/Header header # the time\nfloat64[9] cov\nuint8[] data\n\
                    string<=8 name\nint32[<=3] small\nFinger[2] fingers\n\
                    ================================================================================\n\
                    MSG: pkg/Finger\nfloat64 position\nint16 A = 3\n";
        let reg = parse("pkg/msg/State", text).expect("parse");
        assert_eq!(reg.root, "pkg/State");
        let f = reg.fields("pkg/State").expect("root");
        let names: Vec<&str> = f.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "cov", "data", "name", "small", "fingers"]);
        assert_eq!(f[1].arity, Arity::Fixed(9));
        assert_eq!((f[2].arity, &f[2].base), (Arity::Seq, &Base::Prim(Prim::U8)));
        assert_eq!(f[3].base, Base::Prim(Prim::Str));
        assert_eq!(f[4].arity, Arity::Seq);
        assert_eq!((f[5].arity, &f[5].base), (Arity::Fixed(2), &Base::Msg("pkg/Finger".into())));
        assert_eq!(reg.fields("pkg/Finger").expect("dep").len(), 1, "a constant is not a field");
        assert!(reg.has_header(), "Header and Time come built in when the schema leaves them out");
        assert!(parse("a/msg/B", "c/D x\n").is_err(), "an undefined type is refused");
        assert!(parse("a/msg/B", "a/B me\n").is_err(), "a recursive type is refused");
    }
}
