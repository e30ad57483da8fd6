//! Plain CDR (the serialisation ROS 2's RMWs write), decoded through a [`Registry`] of the
//! file's own message definitions: a 4-byte encapsulation header (`00 01` little-endian,
//! `00 00` big-endian), then the fields in order, each primitive aligned to its size (at most
//! 8) counted from the byte after the header; strings as a u32 length that includes the NUL;
//! sequences as a u32 count and the elements; fixed arrays as the elements; nested messages
//! inline. Every length is checked against the bytes left before anything is allocated.

use super::ros_msg::{Arity, Base, Field, MAX_DEPTH, Prim, Registry};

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

struct Reader<'d> {
    buf: &'d [u8],
    pos: usize,
    le: bool,
}

impl<'d> Reader<'d> {
    fn take(&mut self, n: usize) -> Result<&'d [u8], String> {
        let end = self.pos.checked_add(n).filter(|e| *e <= self.buf.len()).ok_or_else(|| {
            format!("the message ends after {} bytes, {n} more needed at byte {}", self.buf.len(), self.pos)
        })?;
        let out = &self.buf[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    fn align(&mut self, n: usize) {
        self.pos = self.pos.div_ceil(n) * n;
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
        let left = self.buf.len().saturating_sub(self.pos);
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
        let n = match f.arity {
            Arity::One => return self.element(reg, &f.base, depth),
            Arity::Fixed(n) => {
                self.check_count(n, min)?;
                n
            }
            Arity::Seq => self.count(min)?,
        };
        if bytes {
            return self.take(n).map(Value::Bytes);
        }
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            out.push(self.element(reg, &f.base, depth).map_err(|e| at(&format!("[{i}]"), e))?);
        }
        Ok(Value::List(out))
    }

    fn message<'r>(&mut self, reg: &'r Registry, name: &str, depth: usize) -> Result<Value<'r, 'd>, String> {
        if depth > MAX_DEPTH {
            return Err(format!("messages nest deeper than {MAX_DEPTH} levels"));
        }
        let fields = reg.fields(name).ok_or_else(|| format!("the schema does not define {name}"))?;
        if fields.is_empty() {
            // An empty message is one placeholder byte on the wire.
            self.take(1)?;
            return Ok(Value::Msg(Vec::new()));
        }
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = self.field(reg, f, depth).map_err(|e| at(&f.name, e))?;
            out.push((f.name.as_str(), v));
        }
        Ok(Value::Msg(out))
    }
}

/// Decodes one CDR message of the registry's root type.
pub fn decode<'r, 'd>(reg: &'r Registry, data: &'d [u8]) -> Result<Value<'r, 'd>, String> {
    let (Some(head), Some(body)) = (data.get(..4), data.get(4..)) else {
        return Err(format!("is {} bytes, shorter than the 4-byte CDR encapsulation header", data.len()));
    };
    let le = match [head[0], head[1]] {
        [0, 1] => true,
        [0, 0] => false,
        [a, b] => {
            return Err(format!(
                "has CDR encapsulation 0x{a:02x}{b:02x}; only plain CDR (0x0001 little-endian, 0x0000 big-endian) is read"
            ));
        }
    };
    Reader { buf: body, pos: 0, le }.message(reg, &reg.root, 0)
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
        assert!(decode(&reg, &[0, 3, 0, 0, 0]).expect_err("pl_cdr").contains("0x0003"));
    }
}
