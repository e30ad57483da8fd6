//! Names to types: once a schema's definitions are all parsed, each member's type is looked up
//! as IDL scopes names (the innermost enclosing module first, then outwards), typedefs are
//! expanded, and arrays are flattened (CDR lays `T x[2][3]` out as six `T`), giving the
//! fields of the [`Registry`] the decoder walks.

use super::{IdlError, Member, Parser, TypeRef, key};
use crate::ingest::ros_msg::{Arity, Base, Ext, Field, MAX_DEPTH, normalise};
use std::collections::HashMap;

/// `pkg::msg::Type` → `pkg/Type`, the registry's names (as `ros2msg` schemas give them).
fn registry_name(scoped: &str) -> String {
    normalise(&scoped.replace("::", "/"), "")
}

/// The names a type has, built into ROS, that a schema may leave out.
const BUILTIN: [&str; 3] =
    ["std_msgs::msg::Header", "builtin_interfaces::msg::Time", "builtin_interfaces::msg::Duration"];

/// A resolved type: the element and how many.
type Shape = (Base, Arity);

fn dims_of(p: &Parser<'_>, line: usize, (base, arity): Shape, dims: &[usize]) -> Result<Shape, IdlError> {
    if dims.is_empty() {
        return Ok((base, arity));
    }
    let n = dims.iter().try_fold(1usize, |a, d| a.checked_mul(*d));
    let n = n.ok_or_else(|| p.unsupported(line, "an array of more than 2^64 elements"))?;
    match arity {
        Arity::One => Ok((base, Arity::Fixed(n))),
        Arity::Fixed(m) => {
            let total = n.checked_mul(m).ok_or_else(|| p.unsupported(line, "an array that large"))?;
            Ok((base, Arity::Fixed(total)))
        }
        Arity::Seq => Err(p.unsupported(line, "an array of sequences")),
    }
}

fn lookup(p: &Parser<'_>, ty: &TypeRef, line: usize, depth: usize) -> Result<Shape, IdlError> {
    if depth > MAX_DEPTH {
        return Err(IdlError::Malformed(format!("{}: typedefs nest deeper than {MAX_DEPTH} levels", p.here(line))));
    }
    match ty {
        TypeRef::Prim(prim) => Ok((Base::Prim(*prim), Arity::One)),
        TypeRef::Seq(inner) => match lookup(p, inner, line, depth + 1)? {
            (base, Arity::One) => Ok((base, Arity::Seq)),
            _ => Err(p.unsupported(line, "a sequence of arrays or sequences")),
        },
        TypeRef::Named { scope, path } => {
            let absolute = path.first().is_some_and(String::is_empty);
            let name = path.iter().filter(|s| !s.is_empty()).cloned().collect::<Vec<_>>().join("::");
            let outer = if absolute { 0 } else { scope.len() };
            for i in (0..=outer).rev() {
                let k = key(&scope[..i], &name);
                if let Some((ty, dims, at)) = p.typedefs.get(&k) {
                    let shape = lookup(p, ty, *at, depth + 1)?;
                    return dims_of(p, *at, shape, dims);
                }
                if p.structs.contains_key(&k) {
                    return Ok((Base::Msg(registry_name(&k)), Arity::One));
                }
            }
            if BUILTIN.contains(&name.as_str()) {
                return Ok((Base::Msg(registry_name(&name)), Arity::One));
            }
            Err(IdlError::Malformed(format!("{}: the type {name} is not defined in the schema", p.here(line))))
        }
    }
}

fn field(p: &Parser<'_>, m: &Member) -> Result<Field, IdlError> {
    let shape = lookup(p, &m.ty, m.line, 0)?;
    let (base, arity) = dims_of(p, m.line, shape, &m.dims)?;
    Ok(Field { name: m.name.clone(), base, arity })
}

/// What a schema defines: the fields of each type, and the extensibility of those that state one.
pub(super) type Defs = (HashMap<String, Vec<Field>>, HashMap<String, Ext>);

/// The registry's definitions and the explicit extensibility of structs that give one.
pub(super) fn registry(p: &Parser<'_>) -> Result<Defs, IdlError> {
    let mut defs = HashMap::new();
    let mut ext = HashMap::new();
    for (k, (members, e)) in &p.structs {
        let fields = members.iter().map(|m| field(p, m)).collect::<Result<Vec<_>, _>>()?;
        defs.insert(registry_name(k), fields);
        if let Some(e) = e {
            ext.insert(registry_name(k), *e);
        }
    }
    Ok((defs, ext))
}
