//! A NetCDF-3 writer (the classic format, CDF-1, as the NetCDF User's Guide specifies it):
//! fixed dimensions, global and variable attributes of text, doubles, floats and shorts,
//! variables of doubles, floats or shorts, big-endian, each padded to 4 bytes. Enough to write a
//! forecast's layout (what `perturb` writes, and the small files of the reader's tests); every
//! file it writes is read back by the reader ([`super::read`]).

use crate::{Error, Result};
use std::path::Path;

/// An attribute's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Attr {
    /// Text (`NC_CHAR`).
    Text(String),
    /// One double (`NC_DOUBLE`).
    Double(f64),
    /// One float (`NC_FLOAT`).
    Float(f32),
    /// One short (`NC_SHORT`).
    Short(i16),
}

impl Attr {
    /// A text attribute.
    pub fn text(s: &str) -> Attr {
        Attr::Text(s.to_string())
    }
}

/// A variable's values, row-major over its dimensions.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// `NC_DOUBLE`.
    Double(Vec<f64>),
    /// `NC_FLOAT`.
    Float(Vec<f32>),
    /// `NC_SHORT`.
    Short(Vec<i16>),
}

impl Data {
    fn len(&self) -> usize {
        match self {
            Data::Double(d) => d.len(),
            Data::Float(d) => d.len(),
            Data::Short(d) => d.len(),
        }
    }

    /// `(nc_type, bytes padded to 4)`.
    fn kind_and_size(&self) -> (u32, usize) {
        match self {
            Data::Double(d) => (6, d.len() * 8),
            Data::Float(d) => (5, d.len() * 4),
            Data::Short(d) => (3, (d.len() * 2).div_ceil(4) * 4),
        }
    }
}

/// A variable: its name, its dimensions (indices into the file's), attributes and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// Name.
    pub name: String,
    /// Dimension indices, slowest first.
    pub dims: Vec<usize>,
    /// Attributes.
    pub attrs: Vec<(String, Attr)>,
    /// Values.
    pub data: Data,
}

fn pad(b: &mut Vec<u8>) {
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
}

fn name(b: &mut Vec<u8>, s: &str) {
    b.extend((s.len() as u32).to_be_bytes());
    b.extend(s.as_bytes());
    pad(b);
}

fn attrs(b: &mut Vec<u8>, a: &[(String, Attr)]) {
    if a.is_empty() {
        b.extend([0u8; 8]);
        return;
    }
    b.extend(12u32.to_be_bytes());
    b.extend((a.len() as u32).to_be_bytes());
    for (n, v) in a {
        name(b, n);
        match v {
            Attr::Text(t) => {
                b.extend(2u32.to_be_bytes());
                name(b, t);
            }
            Attr::Double(d) => {
                b.extend(6u32.to_be_bytes());
                b.extend(1u32.to_be_bytes());
                b.extend(d.to_be_bytes());
            }
            Attr::Float(f) => {
                b.extend(5u32.to_be_bytes());
                b.extend(1u32.to_be_bytes());
                b.extend(f.to_be_bytes());
            }
            Attr::Short(s) => {
                b.extend(3u32.to_be_bytes());
                b.extend(1u32.to_be_bytes());
                b.extend(s.to_be_bytes());
                pad(b);
            }
        }
    }
}

/// The bytes of a file with dimensions `dims` (name, length), global attributes `globals`
/// and variables `vars`. Refused: a variable whose values do not fill its dimensions, a
/// dimension index out of range, and a file past the format's 2 GiB offsets.
pub fn encode(
    dims: &[(String, usize)],
    globals: &[(String, Attr)],
    vars: &[Var],
) -> Result<Vec<u8>> {
    for v in vars {
        let mut want = 1usize;
        for &d in &v.dims {
            let Some((_, l)) = dims.get(d) else {
                return Err(Error::invalid(
                    format!("variable `{}`", v.name),
                    format!(
                        "dimension index {d} but the file has {} dimensions",
                        dims.len()
                    ),
                ));
            };
            want *= l;
        }
        if v.data.len() != want {
            return Err(Error::invalid(
                format!("variable `{}`", v.name),
                format!("{} values for dimensions of {want}", v.data.len()),
            ));
        }
    }
    let header = |offsets: &[u32]| {
        let mut b = b"CDF\x01".to_vec();
        b.extend(0u32.to_be_bytes());
        b.extend(10u32.to_be_bytes());
        b.extend((dims.len() as u32).to_be_bytes());
        for (n, l) in dims {
            name(&mut b, n);
            b.extend((*l as u32).to_be_bytes());
        }
        attrs(&mut b, globals);
        b.extend(11u32.to_be_bytes());
        b.extend((vars.len() as u32).to_be_bytes());
        for (v, off) in vars.iter().zip(offsets) {
            name(&mut b, &v.name);
            b.extend((v.dims.len() as u32).to_be_bytes());
            for d in &v.dims {
                b.extend((*d as u32).to_be_bytes());
            }
            attrs(&mut b, &v.attrs);
            let (ty, size) = v.data.kind_and_size();
            b.extend(ty.to_be_bytes());
            b.extend((size as u32).to_be_bytes());
            b.extend(off.to_be_bytes());
        }
        b
    };
    let mut offsets = Vec::new();
    let mut at = header(&vec![0; vars.len()]).len() as u64;
    for v in vars {
        if at > i32::MAX as u64 {
            return Err(Error::invalid(
                "NetCDF-3 file",
                "more than 2 GiB of data: the classic format's offsets cannot address it",
            ));
        }
        offsets.push(at as u32);
        at += v.data.kind_and_size().1 as u64;
    }
    let mut b = header(&offsets);
    b.reserve(at as usize - b.len());
    for v in vars {
        match &v.data {
            Data::Double(d) => d.iter().for_each(|x| b.extend(x.to_be_bytes())),
            Data::Float(d) => d.iter().for_each(|x| b.extend(x.to_be_bytes())),
            Data::Short(s) => {
                s.iter().for_each(|x| b.extend(x.to_be_bytes()));
                pad(&mut b);
            }
        }
    }
    Ok(b)
}

/// [`encode`] written to `path` (through a temporary file and a rename).
pub fn write(
    path: &Path,
    dims: &[(String, usize)],
    globals: &[(String, Attr)],
    vars: &[Var],
) -> Result<()> {
    crate::fsutil::write_atomic(path, &encode(dims, globals, vars)?)
}
