//! ROS 2 message definitions in OMG IDL (`ros2idl`, the schema encoding rosbag2 writes for
//! types defined in `.idl` files): every definition, the root type's included, follows a line
//! of 80 `=` and an `IDL: <pkg>/msg/<Type>` line, in any order (rosbag2's
//! `docs/message_definition_encoding.md`). Parsed into the same [`Registry`] the `ros2msg`
//! parser fills, so the CDR decoder and every mapping work unchanged.
//!
//! The subset read is what `rosidl_adapter` generates and what hand-written ROS IDL uses:
//! nested `module`s, `struct`s, `typedef`s (rosidl writes fixed arrays as
//! `typedef double double__9[9];`), `const`s (in `<Type>_Constants` modules; not fields),
//! the primitive types (`boolean`, `octet`, `char`, `short`, `long`, `long long` and their
//! `unsigned` forms, `float`, `double`, `int8` … `uint64`), `string`, `string<N>`, `wstring`,
//! `sequence<T>`, `sequence<T, N>` and arrays `T name[N][M]` (flattened, as CDR lays them
//! out). Annotations are skipped, except `@final`, `@appendable`, `@mutable` and
//! `@extensibility(…)`, which XCDR2 needs. Anything else (`enum`, `union`, `bitmask`, `map`,
//! inheritance, `wchar`, `long double`, `any`, fixed-point) is refused naming its line.

mod lex;
mod resolve;
mod types;

use super::ros_msg::{Ext, Prim, Registry, finish};
use lex::{Tok, lex};
use std::collections::HashMap;

/// Why a `ros2idl` schema is not read: malformed text, or a construct Cairn does not read.
#[derive(Debug, PartialEq, Eq)]
pub enum IdlError {
    /// The text is not IDL as ROS writes it (a syntax error, an undefined type).
    Malformed(String),
    /// Valid IDL with a construct Cairn does not decode.
    Unsupported(String),
}

impl std::fmt::Display for IdlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IdlError::Malformed(m) | IdlError::Unsupported(m) => f.write_str(m),
        }
    }
}

/// A type as written, resolved once every definition is known.
#[derive(Clone, Debug)]
enum TypeRef {
    Prim(Prim),
    /// A scoped or bare name, with the module scope it was written in.
    Named {
        scope: Vec<String>,
        path: Vec<String>,
    },
    Seq(Box<TypeRef>),
}

#[derive(Clone, Debug)]
struct Member {
    name: String,
    ty: TypeRef,
    dims: Vec<usize>,
    line: usize,
}

/// The definitions of a schema as parsed, before their names are resolved.
#[derive(Debug)]
struct Parser<'t> {
    toks: &'t [(Tok, usize)],
    at: usize,
    lines: Vec<&'t str>,
    scope: Vec<String>,
    /// `a::b::T` → members.
    structs: HashMap<String, (Vec<Member>, Option<Ext>)>,
    typedefs: HashMap<String, (TypeRef, Vec<usize>, usize)>,
}

fn key(scope: &[String], name: &str) -> String {
    let mut parts = scope.to_vec();
    parts.push(name.to_owned());
    parts.join("::")
}

impl<'t> Parser<'t> {
    fn line(&self) -> usize {
        self.toks.get(self.at).or(self.toks.last()).map_or(1, |t| t.1)
    }

    /// `line 12 (`  double x[;`)`: where the parse stands.
    fn here(&self, line: usize) -> String {
        let text = self.lines.get(line.wrapping_sub(1)).map_or("", |l| l.trim());
        format!("line {line} ({text:?})")
    }

    fn malformed(&self, what: &str) -> IdlError {
        let found = self.toks.get(self.at).map_or_else(|| "the end of the text".to_owned(), |t| t.0.to_string());
        IdlError::Malformed(format!("{}: expected {what}, found {found}", self.here(self.line())))
    }

    fn unsupported(&self, line: usize, what: &str) -> IdlError {
        IdlError::Unsupported(format!("{}: {what} is not read", self.here(line)))
    }

    fn peek(&self) -> Option<&'t Tok> {
        self.toks.get(self.at).map(|t| &t.0)
    }

    fn next(&mut self) -> Option<&'t Tok> {
        let t = self.toks.get(self.at).map(|t| &t.0);
        self.at += 1;
        t
    }

    fn eat(&mut self, p: &str) -> bool {
        if matches!(self.peek(), Some(Tok::Punct(q)) if *q == p) {
            self.at += 1;
            return true;
        }
        false
    }

    fn expect(&mut self, p: &str) -> Result<(), IdlError> {
        if self.eat(p) { Ok(()) } else { Err(self.malformed(&format!("`{p}`"))) }
    }

    fn word(&mut self) -> Result<String, IdlError> {
        match self.peek() {
            Some(Tok::Word(w)) => {
                self.at += 1;
                Ok(w.clone())
            }
            _ => Err(self.malformed("a name")),
        }
    }

    fn is_word(&self, w: &str) -> bool {
        matches!(self.peek(), Some(Tok::Word(x)) if x == w)
    }

    fn int(&mut self) -> Result<usize, IdlError> {
        match self.peek() {
            Some(Tok::Int(n)) => {
                self.at += 1;
                usize::try_from(*n).map_err(|_| self.malformed("a length"))
            }
            Some(Tok::Word(_)) => Err(self.unsupported(self.line(), "a length given by a constant's name")),
            _ => Err(self.malformed("a length")),
        }
    }

    /// Skips annotations; returns the extensibility one, if any.
    fn annotations(&mut self) -> Result<Option<Ext>, IdlError> {
        let mut ext = None;
        while self.eat("@") {
            let name = self.word()?;
            let mut args = Vec::new();
            if self.eat("(") {
                let mut depth = 1;
                while depth > 0 {
                    match self.next() {
                        Some(Tok::Punct("(")) => depth += 1,
                        Some(Tok::Punct(")")) => depth -= 1,
                        Some(Tok::Word(w)) => args.push(w.to_ascii_lowercase()),
                        Some(_) => {}
                        None => return Err(self.malformed("`)` closing the annotation")),
                    }
                }
            }
            let word = if name == "extensibility" { args.first().cloned().unwrap_or_default() } else { name };
            ext = match word.to_ascii_lowercase().as_str() {
                "final" => Some(Ext::Final),
                "appendable" => Some(Ext::Appendable),
                "mutable" => Some(Ext::Mutable),
                _ => ext,
            };
        }
        Ok(ext)
    }

    fn definitions(&mut self, inner: bool) -> Result<(), IdlError> {
        loop {
            let ext = self.annotations()?;
            let line = self.line();
            match self.peek() {
                None if !inner => return Ok(()),
                None => return Err(self.malformed("`}` closing the module")),
                Some(Tok::Punct("}")) if inner => return Ok(()),
                Some(Tok::Punct(";")) => self.at += 1,
                Some(Tok::Word(w)) => match w.as_str() {
                    "module" => {
                        self.at += 1;
                        let name = self.word()?;
                        self.expect("{")?;
                        self.scope.push(name);
                        self.definitions(true)?;
                        self.scope.pop();
                        self.expect("}")?;
                        self.expect(";")?;
                    }
                    "struct" => self.structure(ext)?,
                    "typedef" => {
                        self.at += 1;
                        let ty = self.type_ref()?;
                        let (name, dims) = self.declarator()?;
                        self.expect(";")?;
                        self.typedefs.insert(key(&self.scope, &name), (ty, dims, line));
                    }
                    "const" => {
                        // A constant is not on the wire; its value is not needed.
                        while !self.eat(";") {
                            self.next().ok_or_else(|| self.malformed("`;` ending the constant"))?;
                        }
                    }
                    other @ ("enum" | "union" | "bitmask" | "bitset" | "interface" | "valuetype" | "exception") => {
                        return Err(self.unsupported(line, &format!("`{other}`")));
                    }
                    _ => return Err(self.malformed("a definition (module, struct, typedef or const)")),
                },
                Some(_) => return Err(self.malformed("a definition (module, struct, typedef or const)")),
            }
        }
    }

    fn structure(&mut self, ext: Option<Ext>) -> Result<(), IdlError> {
        self.at += 1;
        let line = self.line();
        let name = self.word()?;
        if self.eat(";") {
            return Ok(()); // A forward declaration.
        }
        if self.eat(":") {
            return Err(self.unsupported(line, "struct inheritance"));
        }
        self.expect("{")?;
        let mut members = Vec::new();
        loop {
            self.annotations()?;
            if self.eat("}") {
                break;
            }
            let line = self.line();
            let ty = self.type_ref()?;
            loop {
                let (name, dims) = self.declarator()?;
                members.push(Member { name, ty: ty.clone(), dims, line });
                if !self.eat(",") {
                    break;
                }
            }
            self.expect(";")?;
        }
        self.expect(";")?;
        self.structs.insert(key(&self.scope, &name), (members, ext));
        Ok(())
    }

    fn declarator(&mut self) -> Result<(String, Vec<usize>), IdlError> {
        let name = self.word()?;
        let mut dims = Vec::new();
        while self.eat("[") {
            dims.push(self.int()?);
            self.expect("]")?;
        }
        Ok((name, dims))
    }
}

/// Parses a schema's `ros2idl` text for the type `root` (`pkg/msg/Type`).
pub fn parse(root: &str, text: &str) -> Result<Registry, IdlError> {
    let toks = lex(text).map_err(IdlError::Malformed)?;
    let mut p = Parser {
        toks: &toks,
        at: 0,
        lines: text.lines().collect(),
        scope: Vec::new(),
        structs: HashMap::new(),
        typedefs: HashMap::new(),
    };
    p.definitions(false)?;
    let (defs, ext) = resolve::registry(&p)?;
    finish(defs, ext, &super::ros_msg::normalise(root, "")).map_err(IdlError::Malformed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::ros_msg::{Arity, Base};

    const IMU: &str = "================================================================================
IDL: sensor_msgs/msg/Imu
// generated from rosidl_adapter/resource/msg.idl.em
#include \"std_msgs/msg/Header.idl\"

module sensor_msgs {
  module msg {
    typedef double double__9[9];
    module Imu_Constants {
      const int8 STATUS = -1;
      const string NAME = \"a;b}\";
    };
    @verbatim (language=\"comment\", text=
      \"This is a message to hold data from an IMU\" \"\\n\"
      \"(Inertial Measurement Unit)\")
    struct Imu {
      std_msgs::msg::Header header;
      geometry_msgs::msg::Quaternion orientation;
      @verbatim (language=\"comment\", text=\"Row major about x, y, z axes\")
      double__9 orientation_covariance;
      unsigned long long count, other;
      sequence<Quaternion, 3> qs;
      string<8> tag;
      octet grid[2][3];
    };
  };
};
================================================================================
IDL: geometry_msgs/msg/Quaternion
module geometry_msgs { module msg { @appendable struct Quaternion {
  @default (value=0.0) double x; double y; double z;
  @default (value=1.0) double w;
}; }; };
";

    #[test]
    fn parses_what_rosidl_generates() {
        let reg = parse("sensor_msgs/msg/Imu", IMU).map_err(|e| e.to_string());
        let err = reg.expect_err("Quaternion is looked up in sensor_msgs::msg, where it is not");
        assert!(err.contains("line 22") && err.contains("Quaternion is not defined"), "{err}");
        let text = IMU.replace("sequence<Quaternion, 3>", "sequence<geometry_msgs::msg::Quaternion, 3>");
        let reg = parse("sensor_msgs/msg/Imu", &text).expect("parse");
        assert_eq!(reg.root, "sensor_msgs/Imu");
        let f = reg.fields("sensor_msgs/Imu").expect("root");
        let names: Vec<&str> = f.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "orientation", "orientation_covariance", "count", "other", "qs", "tag", "grid"]);
        assert_eq!(f[1].base, Base::Msg("geometry_msgs/Quaternion".into()));
        assert_eq!((&f[2].base, f[2].arity), (&Base::Prim(Prim::F64), Arity::Fixed(9)), "the typedef expanded");
        assert_eq!((&f[4].base, f[4].arity), (&Base::Prim(Prim::U64), Arity::One));
        assert_eq!(f[5].arity, Arity::Seq, "a bounded sequence is a sequence on the wire");
        assert_eq!(f[6].base, Base::Prim(Prim::Str));
        assert_eq!((&f[7].base, f[7].arity), (&Base::Prim(Prim::Byte), Arity::Fixed(6)), "arrays flattened");
        assert!(reg.has_header(), "Header and Time come built in when the schema leaves them out");
        assert_eq!(reg.ext.get("geometry_msgs/Quaternion"), Some(&Ext::Appendable));
        assert_eq!(reg.ext.get("sensor_msgs/Imu"), None);
    }

    #[test]
    fn refuses_what_it_does_not_read_naming_the_line() {
        let unsupported = |body: &str| match parse("a/msg/B", &format!("module a {{ module msg {{\n{body}\n}}; }};")) {
            Err(IdlError::Unsupported(m)) => m,
            other => panic!("{body}: {other:?}"),
        };
        assert!(unsupported("enum Colour { RED, GREEN };").starts_with("line 2 (\"enum Colour"));
        assert!(unsupported("union U switch (long) { case 1: long a; };").contains("`union` is not read"));
        assert!(unsupported("struct B { wchar c; };").contains("the type `wchar` is not read"));
        assert!(unsupported("struct B { long double c; };").contains("`long double` is not read"));
        assert!(unsupported("struct C {}; struct B : C { long c; };").contains("inheritance"));
        assert!(unsupported("struct B { sequence<sequence<long>> c; };").contains("a sequence of arrays or sequences"));
        let malformed = |text: &str| match parse("a/msg/B", text) {
            Err(IdlError::Malformed(m)) => m,
            other => panic!("{text}: {other:?}"),
        };
        let m = malformed("module a {\n  module msg {\n    struct B { double x[; };\n  };\n};");
        assert_eq!(m, "line 3 (\"struct B { double x[; };\"): expected a length, found `;`");
        assert!(malformed("module a { struct B { long x; };").contains("the end of the text"));
        assert!(malformed("module a { module msg { struct C { long x; }; }; };").contains("does not define a/B"));
        let m = malformed("module a { module msg { struct B { B me; }; }; };");
        assert!(m.contains("deeper than"), "a recursive type: {m}");
    }
}
