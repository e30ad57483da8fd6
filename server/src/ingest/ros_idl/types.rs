//! Type specifications: the primitive types by their IDL names (and ROS's `int8` … `uint64`
//! aliases), `string<N>`, `sequence<T, N>`, scoped names; what is not read is refused here,
//! naming the line.

use super::lex::Tok;
use super::{IdlError, Parser, TypeRef};
use crate::ingest::ros_msg::Prim;

impl Parser<'_> {
    pub(super) fn type_ref(&mut self) -> Result<TypeRef, IdlError> {
        let line = self.line();
        let first = match self.peek() {
            Some(Tok::Punct("::")) => String::new(),
            _ => self.word()?,
        };
        let prim = |p| Ok(TypeRef::Prim(p));
        match first.as_str() {
            "sequence" => {
                self.expect("<")?;
                let inner = self.type_ref()?;
                if self.eat(",") {
                    self.int()?;
                }
                self.expect(">")?;
                return Ok(TypeRef::Seq(Box::new(inner)));
            }
            "string" | "wstring" => {
                if self.eat("<") {
                    self.int()?;
                    self.expect(">")?;
                }
                return prim(if first == "string" { Prim::Str } else { Prim::WStr });
            }
            "unsigned" => {
                let w = self.word()?;
                let long_long = w == "long" && self.is_word("long");
                if long_long {
                    self.at += 1;
                }
                return match (w.as_str(), long_long) {
                    ("short", _) => prim(Prim::U16),
                    ("long", false) => prim(Prim::U32),
                    ("long", true) => prim(Prim::U64),
                    _ => Err(self.malformed("short or long after unsigned")),
                };
            }
            "long" => {
                if self.is_word("long") {
                    self.at += 1;
                    return prim(Prim::I64);
                }
                if self.is_word("double") {
                    return Err(self.unsupported(line, "`long double`"));
                }
                return prim(Prim::I32);
            }
            "wchar" | "any" | "fixed" | "map" | "Object" | "ValueBase" => {
                return Err(self.unsupported(line, &format!("the type `{first}`")));
            }
            _ => {}
        }
        if let Some(p) = primitive(&first) {
            return prim(p);
        }
        // A scoped name: `pkg::msg::Type`, `::pkg::msg::Type` (the first part empty) or a bare `Type`.
        let mut path = vec![first];
        while self.eat("::") {
            path.push(self.word()?);
        }
        Ok(TypeRef::Named { scope: self.scope.clone(), path })
    }
}

fn primitive(word: &str) -> Option<Prim> {
    Some(match word {
        "boolean" => Prim::Bool,
        "octet" => Prim::Byte,
        "char" => Prim::Char,
        "short" | "int16" => Prim::I16,
        "float" => Prim::F32,
        "double" => Prim::F64,
        "int8" => Prim::I8,
        "uint8" => Prim::U8,
        "uint16" => Prim::U16,
        "int32" => Prim::I32,
        "uint32" => Prim::U32,
        "int64" => Prim::I64,
        "uint64" => Prim::U64,
        _ => return None,
    })
}
