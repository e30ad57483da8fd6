//! CDR (the serialisation ROS 2's RMWs write), decoded through a [`Registry`] of the file's
//! own message definitions: a 4-byte encapsulation header, then the fields in order; strings
//! as a u32 length that includes the NUL; sequences as a u32 count and the elements; fixed
//! arrays as the elements; nested messages inline. Every length is checked against the bytes
//! left before anything is allocated. Positions count from the byte after the header, which
//! is also where alignment counts from.
//!
//! - Plain CDR (XCDR1; `00 01` little-endian, `00 00` big-endian): each primitive aligned to
//!   its size, at most 8.
//! - XCDR2 (DDS-XTypes 1.3, 7.4.3; `00 07`/`00 06` PLAIN_CDR2 for a final root type,
//!   `00 09`/`00 08` D_CDR2 for an appendable one): primitives align to at most 4; an
//!   appendable struct is preceded by a DHEADER (a u32 byte length; members past the ones the
//!   schema knows are skipped), and so is every sequence or array whose elements are not
//!   primitive (structs, strings). A type's extensibility is the one its IDL states, else the
//!   root's (a writer uses one for all the types of a message). PL_CDR2 (`00 0b`/`00 0a`,
//!   mutable types with a member header each) is refused by name, as is XCDR1's PL_CDR.

use super::ros_msg::{Arity, Base, Ext, Field, MAX_DEPTH, Prim, Registry};

/// A decoded value. Byte arrays borrow the message (images are not copied).
#[derive(Clone, Debug, PartialEq)]
pub enum Value<'r, 'd> {
    /// A number (bool, char and the integers included) and the type it had.
    Num(f64, Prim),
    /// A string (lossy UTF-8).
    Str(String),
    /// A `uint8`/`byte`/`char` array or sequence.
    Bytes(&'d [u8]),
    /// Any other array or sequence.
    List(Vec<Value<'r, 'd>>),
    /// A message: its fields in order, by name.
    Msg(Vec<(&'r str, Value<'r, 'd>)>),
}

impl<'r, 'd> Value<'r, 'd> {
    /// The field `name` of a message value.
    pub fn get(&self, name: &str) -> Option<&Value<'r, 'd>> {
        match self {
            Value::Msg(fields) => fields.iter().find(|(n, _)| *n == name).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The value at a dotted path (`header.stamp.sec`).
    pub fn at(&self, path: &str) -> Option<&Value<'r, 'd>> {
        path.split('.').try_fold(self, |v, name| v.get(name))
    }

    /// A number's value.
    pub fn num(&self) -> Option<f64> {
        if let Value::Num(x, _) = self { Some(*x) } else { None }
    }

    /// A string's value.
    pub fn str(&self) -> Option<&str> {
        if let Value::Str(s) = self { Some(s) } else { None }
    }
}

/// Why a message does not decode: the field path and what is wrong.
fn at(path: &str, why: String) -> String {
    match why.strip_prefix("field ") {
        Some(rest) if rest.starts_with('[') => format!("field {path}{rest}"),
        Some(rest) => format!("field {path}.{rest}"),
        None => format!("field {path}: {why}"),
    }
}

/// What the encapsulation header says: byte order, and for XCDR2 the root's extensibility.
#[derive(Clone, Copy, Debug)]
struct Encoding {
    le: bool,
    /// `None` for XCDR1, else the extensibility of types the schema says nothing of.
    v2: Option<Ext>,
}

struct Reader<'d> {
    buf: &'d [u8],
    pos: usize,
    le: bool,
    v2: Option<Ext>,
    /// The end of the innermost DHEADER's span, if any: nothing inside may read past it.
    bound: Option<usize>,
}

impl<'d> Reader<'d> {
    fn take(&mut self, n: usize) -> Result<&'d [u8], String> {
        let limit = self.bound.unwrap_or(self.buf.len());
        let end = self.pos.checked_add(n).filter(|e| *e <= limit).ok_or_else(|| match self.bound {
            Some(b) => format!("its DHEADER ends it at byte {b}, {n} more bytes needed at byte {}", self.pos),
            None => format!("the message ends after {} bytes, {n} more needed at byte {}", self.buf.len(), self.pos),
        })?;
        let out = &self.buf[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    fn align(&mut self, n: usize) {
        // XCDR2 aligns 8-byte primitives to 4 (XTypes 1.3, 7.4.3.4.1: MAXALIGN 4).
        let n = if self.v2.is_some() { n.min(4) } else { n };
        self.pos = self.pos.div_ceil(n) * n;
    }

    /// Reads a DHEADER and bounds what follows by it; returns the bound to restore.
    fn dheader(&mut self) -> Result<(Option<usize>, usize), String> {
        let at = self.pos.div_ceil(4) * 4;
        let len = self.u32().map_err(|e| format!("the DHEADER at byte {at} is cut off: {e}"))? as usize;
        let left = self.bound.unwrap_or(self.buf.len()).saturating_sub(self.pos);
        if len > left {
            return Err(format!("the DHEADER at byte {at} claims {len} bytes, more than the {left} left"));
        }
        let end = self.pos + len;
        Ok((self.bound.replace(end), end))
    }

    /// Leaves a DHEADER's span: at its end (what the schema does not know is skipped).
    fn leave(&mut self, (outer, end): (Option<usize>, usize)) {
        self.bound = outer;
        self.pos = end;
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.align(4);
        let b: [u8; 4] = self.take(4)?.try_into().map_err(|_| "short read")?;
        Ok(if self.le { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    }

    /// A count of elements of at least `min` bytes each, checked against the bytes left.
    fn count(&mut self, min: usize) -> Result<usize, String> {
        let n = self.u32()? as usize;
        self.check_count(n, min)?;
        Ok(n)
    }

    fn check_count(&self, n: usize, min: usize) -> Result<(), String> {
        let left = self.bound.unwrap_or(self.buf.len()).saturating_sub(self.pos);
        if n.saturating_mul(min.max(1)) > left {
            return Err(format!("claims {n} elements, more than the {left} bytes left at byte {} hold", self.pos));
        }
        Ok(())
    }

    fn prim(&mut self, p: Prim) -> Result<Value<'static, 'd>, String> {
        macro_rules! num {
            ($t:ty) => {{
                let size = std::mem::size_of::<$t>();
                self.align(size);
                let b = self.take(size)?.try_into().map_err(|_| "short read")?;
                if self.le { <$t>::from_le_bytes(b) } else { <$t>::from_be_bytes(b) }
            }};
        }
        #[expect(clippy::cast_precision_loss, reason = "64-bit integers beyond 2^53 are shown rounded")]
        let x = match p {
            Prim::Bool | Prim::Byte | Prim::Char | Prim::U8 => f64::from(num!(u8)),
            Prim::I8 => f64::from(num!(i8)),
            Prim::I16 => f64::from(num!(i16)),
            Prim::U16 => f64::from(num!(u16)),
            Prim::I32 => f64::from(num!(i32)),
            Prim::U32 => f64::from(num!(u32)),
            Prim::I64 => num!(i64) as f64,
            Prim::U64 => num!(u64) as f64,
            Prim::F32 => f64::from(num!(f32)),
            Prim::F64 => num!(f64),
            Prim::Str => {
                let n = self.count(1)?;
                let bytes = self.take(n)?;
                let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
                return Ok(Value::Str(String::from_utf8_lossy(text).into_owned()));
            }
            Prim::WStr => return Err("wstring fields are not read".into()),
        };
        Ok(Value::Num(x, p))
    }

    fn element<'r>(&mut self, reg: &'r Registry, base: &Base, depth: usize) -> Result<Value<'r, 'd>, String> {
        match base {
            Base::Prim(p) => self.prim(*p),
            Base::Msg(name) => self.message(reg, name, depth + 1),
        }
    }

    fn field<'r>(&mut self, reg: &'r Registry, f: &Field, depth: usize) -> Result<Value<'r, 'd>, String> {
        let bytes = matches!(f.base, Base::Prim(Prim::U8 | Prim::Byte | Prim::Char));
        let min = match &f.base {
            Base::Prim(Prim::Str | Prim::WStr) => 4,
            Base::Prim(p) => p.size(),
            Base::Msg(_) => 1,
        };
        if f.arity == Arity::One {
            return self.element(reg, &f.base, depth);
        }
        // XCDR2: a collection of structs or strings has a DHEADER (7.4.3.5.3).
        let framed = self.v2.is_some() && matches!(f.base, Base::Msg(_) | Base::Prim(Prim::Str | Prim::WStr));
        let span = if framed { Some(self.dheader()?) } else { None };
        let n = match f.arity {
            Arity::Fixed(n) => {
                self.check_count(n, min)?;
                n
            }
            _ => self.count(min)?,
        };
        let value = if bytes {
            self.take(n).map(Value::Bytes)?
        } else {
            let mut out = Vec::with_capacity(n);
            for i in 0..n {
                out.push(self.element(reg, &f.base, depth).map_err(|e| at(&format!("[{i}]"), e))?);
            }
            Value::List(out)
        };
        if let Some(span) = span {
            self.leave(span);
        }
        Ok(value)
    }

    fn message<'r>(&mut self, reg: &'r Registry, name: &str, depth: usize) -> Result<Value<'r, 'd>, String> {
        if depth > MAX_DEPTH {
            return Err(format!("messages nest deeper than {MAX_DEPTH} levels"));
        }
        let fields = reg.fields(name).ok_or_else(|| format!("the schema does not define {name}"))?;
        let span = match self.v2.map(|root| reg.ext.get(name).copied().unwrap_or(root)) {
            None => {
                if fields.is_empty() {
                    // An empty message is one placeholder byte on the wire.
                    self.take(1)?;
                    return Ok(Value::Msg(Vec::new()));
                }
                None
            }
            Some(Ext::Final) => None,
            Some(Ext::Appendable) => Some(self.dheader()?),
            Some(Ext::Mutable) => {
                return Err(format!("{name} is a mutable type (member headers, PL_CDR2), which is not read"));
            }
        };
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = self.field(reg, f, depth).map_err(|e| at(&f.name, e))?;
            out.push((f.name.as_str(), v));
        }
        if let Some(span) = span {
            self.leave(span);
        }
        Ok(Value::Msg(out))
    }
}

/// The encapsulation identifier (XTypes 1.3, 7.6.3.1.2), or why it is not read.
fn encoding(head: [u8; 2]) -> Result<Encoding, String> {
    let v1 = |le| Ok(Encoding { le, v2: None });
    let v2 = |le, ext| Ok(Encoding { le, v2: Some(ext) });
    match head {
        [0, 0] => v1(false),
        [0, 1] => v1(true),
        [0, 6] => v2(false, Ext::Final),
        [0, 7] => v2(true, Ext::Final),
        [0, 8] => v2(false, Ext::Appendable),
        [0, 9] => v2(true, Ext::Appendable),
        [0, 0x0a | 0x0b] => {
            Err("has CDR encapsulation PL_CDR2 (XCDR2 of a mutable type, 0x000a/0x000b), which is not read".into())
        }
        [0, 2 | 3] => {
            Err("has CDR encapsulation PL_CDR (XCDR1 parameter lists, 0x0002/0x0003), which is not read".into())
        }
        [a, b] => Err(format!(
            "has CDR encapsulation 0x{a:02x}{b:02x}; CDR (0x0000/0x0001) and XCDR2 (PLAIN_CDR2 0x0006/0x0007, \
             D_CDR2 0x0008/0x0009) are read"
        )),
    }
}

/// Decodes one CDR or XCDR2 message of the registry's root type.
pub fn decode<'r, 'd>(reg: &'r Registry, data: &'d [u8]) -> Result<Value<'r, 'd>, String> {
    let (Some(head), Some(body)) = (data.get(..2), data.get(4..)) else {
        return Err(format!("is {} bytes, shorter than the 4-byte CDR encapsulation header", data.len()));
    };
    let e = encoding([head[0], head[1]])?;
    Reader { buf: body, pos: 0, le: e.le, v2: e.v2, bound: None }.message(reg, &reg.root, 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::ros_msg::parse;

    /// formats.md section 5.5's JointState, byte for byte (verified there with rosbags).
    #[test]
    fn decodes_the_reference_joint_state() {
        let reg = parse(
            "sensor_msgs/msg/JointState",
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
        )
        .expect("schema");
        let mut data = vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0];
        data.extend([1, 0, 0, 0, 3, 0, 0, 0, b'j', b'1', 0, 0, 1, 0, 0, 0]);
        data.extend(1.0f64.to_le_bytes());
        data.extend([0; 8]);
        let v = decode(&reg, &data).expect("decode");
        assert_eq!(v.at("header.stamp.sec").and_then(Value::num), Some(1.0));
        assert_eq!(v.at("header.stamp.nanosec").and_then(Value::num), Some(2.0));
        assert_eq!(v.at("header.frame_id").and_then(Value::str), Some("ab"));
        assert_eq!(v.get("name"), Some(&Value::List(vec![Value::Str("j1".into())])));
        assert_eq!(v.get("position"), Some(&Value::List(vec![Value::Num(1.0, Prim::F64)])));
        assert_eq!(v.get("effort"), Some(&Value::List(vec![])));
        // Big-endian: the same message with every number's bytes reversed.
        let reg2 = parse("a/msg/B", "uint8 x\nfloat64 y\nuint8[] d\n").expect("schema");
        let mut be = vec![0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        be.extend(2.5f64.to_be_bytes());
        be.extend([0, 0, 0, 2, 9, 8]);
        let v = decode(&reg2, &be).expect("be");
        assert_eq!((v.get("x"), v.get("y")), (Some(&Value::Num(7.0, Prim::U8)), Some(&Value::Num(2.5, Prim::F64))));
        assert_eq!(v.get("d"), Some(&Value::Bytes(&[9, 8])));
        // A count beyond the message, and a truncation, name the field.
        let mut bad = data.clone();
        bad[20] = 0xff;
        bad[23] = 0x7f;
        let e = decode(&reg, &bad).expect_err("huge count");
        assert!(e.starts_with("field name: claims"), "{e}");
        let e = decode(&reg, &data[..40]).expect_err("short");
        assert!(e.starts_with("field position"), "{e}");
        assert!(decode(&reg, &[0, 3, 0, 0, 0]).expect_err("pl_cdr").contains("PL_CDR"));
        assert!(decode(&reg, &[0, 0x0b, 0, 0, 0]).expect_err("pl_cdr2").contains("PL_CDR2"));
        assert!(decode(&reg, &[0, 0x21, 0, 0, 0]).expect_err("unknown").contains("0x0021"));
    }

    /// XCDR2 by hand (XTypes 1.3, 7.4.3): 8-byte values aligned to 4, DHEADERs before
    /// appendable structs and before collections of strings or structs, not before `uint8`s.
    #[test]
    fn decodes_xcdr2_plain_and_delimited() {
        let reg =
            parse("a/msg/B", "uint8 a\nfloat64 x\nstring[] s\nF[] f\n=====\nMSG: a/F\nint16 t\n").expect("schema");
        let le32 = |v: u32| v.to_le_bytes();
        // PLAIN_CDR2 (final): x at byte 4, not 8; the string and struct sequences have DHEADERs.
        let mut plain = vec![0, 7, 0, 0, 7, 0, 0, 0];
        plain.extend(2.5f64.to_le_bytes());
        plain.extend(le32(11));
        plain.extend(le32(1));
        plain.extend(le32(3));
        plain.extend(b"hi\0\0");
        plain.extend(le32(6));
        plain.extend(le32(1));
        plain.extend((-3i16).to_le_bytes());
        let want = |v: &Value<'_, '_>| {
            assert_eq!(v.get("a"), Some(&Value::Num(7.0, Prim::U8)));
            assert_eq!(v.get("x"), Some(&Value::Num(2.5, Prim::F64)));
            assert_eq!(v.get("s"), Some(&Value::List(vec![Value::Str("hi".into())])));
            assert_eq!(v.get("f"), Some(&Value::List(vec![Value::Msg(vec![("t", Value::Num(-3.0, Prim::I16))])])));
        };
        want(&decode(&reg, &plain).expect("plain"));
        // D_CDR2 (appendable): a DHEADER before each struct; F carries two bytes of a member
        // the schema does not know, skipped.
        let mut d = vec![0, 9, 0, 0];
        d.extend(le32(44));
        d.extend([7, 0, 0, 0]);
        d.extend(2.5f64.to_le_bytes());
        d.extend(le32(11));
        d.extend(le32(1));
        d.extend(le32(3));
        d.extend(b"hi\0\0");
        d.extend(le32(12));
        d.extend(le32(1));
        d.extend(le32(4));
        d.extend((-3i16).to_le_bytes());
        d.extend([0xaa, 0xbb]);
        assert_eq!(d.len(), 4 + 4 + 44);
        want(&decode(&reg, &d).expect("delimited"));
        let e = decode(&reg, &d[..30]).expect_err("cut");
        assert_eq!(e, "the DHEADER at byte 0 claims 44 bytes, more than the 22 left");
        let mut inner = d.clone();
        inner[44..48].copy_from_slice(&le32(9));
        let e = decode(&reg, &inner).expect_err("a struct longer than its sequence");
        assert_eq!(e, "field f[0]: the DHEADER at byte 40 claims 9 bytes, more than the 4 left");
        let mut short = d.clone();
        short[44..48].copy_from_slice(&le32(1));
        let e = decode(&reg, &short).expect_err("a member past the struct's end");
        assert!(e.starts_with("field f[0].t: its DHEADER ends it at byte 45, 2 more bytes needed at byte 44"), "{e}");
    }
}
