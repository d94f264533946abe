//! numpy's `.npy` arrays and `.npz` archives, written without numpy: what
//! `diabench export` writes of sample files, so that `numpy.load` reads it with no
//! project code.
//!
//! An `.npy` file is the magic `\x93NUMPY`, the version (1.0), a little-endian `u16`
//! header length and an ASCII header — a Python dict literal with `descr`,
//! `fortran_order` and `shape`, padded with spaces and ended by `\n` so that the data
//! starts at a multiple of 64 bytes — then the data, C order. The header is byte for byte
//! what numpy 2 writes (the same 21-digit room for the first axis to grow in place).
//!
//! An `.npz` is a zip of `NAME.npy` entries. This writer stores them uncompressed (like
//! `numpy.savez`), streams each array's data through a CRC-32 and patches its local
//! header afterwards (so the output must be seekable), and stamps every entry with
//! 1980-01-01 00:00, so the same arrays give the same bytes. It writes no zip64 records:
//! an entry, and the whole archive, must stay under 4 GiB, and a larger one is an
//! error before any of its bytes are written.

use std::io::{self, Seek, SeekFrom, Write};

/// Why an array or the archive could not be written.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    #[error(transparent)]
    Io(#[from] io::Error),
    #[error(
        "array `{name}` ({descr} {shape:?}) would take {bytes} bytes ({gib:.2} GiB), but a .npz entry must stay under 4 GiB (this writer has no zip64): export fewer samples at a time"
    )]
    ArrayTooLarge {
        name: String,
        descr: String,
        shape: Vec<usize>,
        bytes: u64,
        gib: f64,
    },
    #[error(
        "the archive would pass 4 GiB at array `{name}` ({end} bytes so far), but this .npz writer has no zip64: export fewer samples at a time"
    )]
    ArchiveTooLarge { name: String, end: u64 },
    #[error("array `{name}`: {written} bytes written, but {shape:?} needs {bytes}")]
    WrongLength {
        name: String,
        written: u64,
        shape: Vec<usize>,
        bytes: u64,
    },
    #[error("more .npz entries than a zip without zip64 holds")]
    TooManyEntries,
    #[error("the archive would pass 4 GiB, but this .npz writer has no zip64")]
    DirectoryTooLarge,
}

/// The element types `export` needs, as numpy names them (`descr`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    F32,
    I64,
    I32,
    U8,
    Bool,
    /// numpy's fixed-width unicode string (`<U{n}`): `n` UCS-4 code points, zero-padded.
    Unicode(usize),
}

impl Dtype {
    pub fn descr(self) -> String {
        match self {
            Dtype::F32 => "<f4".into(),
            Dtype::I64 => "<i8".into(),
            Dtype::I32 => "<i4".into(),
            Dtype::U8 => "|u1".into(),
            Dtype::Bool => "|b1".into(),
            Dtype::Unicode(n) => format!("<U{n}"),
        }
    }

    pub fn itemsize(self) -> usize {
        match self {
            Dtype::F32 | Dtype::I32 => 4,
            Dtype::I64 => 8,
            Dtype::U8 | Dtype::Bool => 1,
            Dtype::Unicode(n) => 4 * n,
        }
    }
}

/// numpy's alignment of the data after an `.npy` header.
const ARRAY_ALIGN: usize = 64;
/// numpy's room, in the header, for the first axis to grow to this many digits.
const GROWTH_AXIS_MAX_DIGITS: usize = 21;

/// The `.npy` header (version 1.0) of a C-order array of `dtype` and `shape`.
pub fn npy_header(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
    let shape_repr = match shape {
        [] => "()".to_owned(),
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape_repr}, }}",
        dtype.descr()
    );
    if let Some(first) = shape.first() {
        let digits = first.to_string().len();
        dict.push_str(&" ".repeat(GROWTH_AXIS_MAX_DIGITS.saturating_sub(digits)));
    }
    // As numpy: the `\n` counts, and an exact multiple still gets a full 64 of padding.
    let hlen = dict.len() + 1;
    let pad = ARRAY_ALIGN - (MAGIC.len() + 2 + 2 + hlen) % ARRAY_ALIGN;
    let mut out = Vec::with_capacity(MAGIC.len() + 4 + hlen + pad);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    // Our headers are a few hundred bytes at most: the u16 cannot overflow.
    out.extend_from_slice(&u16::try_from(hlen + pad).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(out.len() + pad, b' ');
    out.push(b'\n');
    out
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// The most bytes a zip entry, or an offset into the archive, may hold without zip64
/// (`0xFFFF_FFFF` itself means "see the zip64 record").
pub const ZIP32_LIMIT: u64 = 0xFFFF_FFFE;

const LOCAL_HEADER: u32 = 0x0403_4b50;
const CENTRAL_HEADER: u32 = 0x0201_4b50;
const END_OF_CENTRAL_DIRECTORY: u32 = 0x0605_4b50;
/// Version needed to extract: 2.0 (stored entries, folders); made by: 2.0 on Unix.
const VERSION_NEEDED: u16 = 20;
const VERSION_MADE_BY: u16 = (3 << 8) | 20;
/// MS-DOS time and date of every entry: 00:00:00 on 1980-01-01.
const DOS_TIME: u16 = 0;
const DOS_DATE: u16 = (1 << 5) | 1;
/// External attributes: a regular file, rw-r--r--.
const EXTERNAL_ATTRIBUTES: u32 = 0o100_644 << 16;

#[derive(Debug)]
struct Entry {
    name: String,
    crc: u32,
    size: u32,
    offset: u32,
}

/// Writes an `.npz` archive to `out`, one array at a time, then `finish`.
#[derive(Debug)]
pub struct NpzWriter<W: Write + Seek> {
    out: W,
    at: u64,
    entries: Vec<Entry>,
}

/// Counts and checksums what passes through to the archive.
struct Tap<'a, W: Write> {
    inner: &'a mut W,
    crc: crc32fast::Hasher,
    written: u64,
}

impl<W: Write> Write for Tap<'_, W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc.update(&buf[..n]);
        self.written += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Write + Seek> NpzWriter<W> {
    /// Starts an archive at `out`'s current position 0 (a fresh file or buffer).
    pub fn new(out: W) -> Self {
        NpzWriter {
            out,
            at: 0,
            entries: Vec::new(),
        }
    }

    /// Adds `NAME.npy`: an array of `dtype` and `shape` whose data (C order,
    /// little-endian, exactly `shape`'s product × itemsize bytes) `data` writes. An
    /// array or archive past the zip32 limit is refused before anything is written.
    pub fn array(
        &mut self,
        name: &str,
        dtype: Dtype,
        shape: &[usize],
        data: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> Result<(), NpzError> {
        let entry_name = format!("{name}.npy");
        let header = npy_header(dtype, shape);
        let bytes = shape
            .iter()
            .try_fold(dtype.itemsize() as u64, |n, &d| n.checked_mul(d as u64))
            .and_then(|n| n.checked_add(header.len() as u64))
            .unwrap_or(u64::MAX);
        if bytes > ZIP32_LIMIT {
            return Err(NpzError::ArrayTooLarge {
                name: name.to_owned(),
                descr: dtype.descr(),
                shape: shape.to_vec(),
                bytes,
                gib: bytes as f64 / f64::from(1u32 << 30),
            });
        }
        let local_len = 30 + entry_name.len() as u64;
        let end = self.at + local_len + bytes;
        if end > ZIP32_LIMIT {
            return Err(NpzError::ArchiveTooLarge {
                name: name.to_owned(),
                end,
            });
        }
        let offset = self.at;
        let size = bytes as u32;
        // The CRC is not known yet: written as 0, patched below.
        let local = local_header(&entry_name, 0, size);
        self.out.write_all(&local)?;
        let mut tap = Tap {
            inner: &mut self.out,
            crc: crc32fast::Hasher::new(),
            written: 0,
        };
        tap.write_all(&header)?;
        data(&mut tap)?;
        let (crc, written) = (tap.crc.finalize(), tap.written);
        if written != bytes {
            return Err(NpzError::WrongLength {
                name: name.to_owned(),
                written,
                shape: shape.to_vec(),
                bytes,
            });
        }
        self.out.seek(SeekFrom::Start(offset + 14))?;
        self.out.write_all(&crc.to_le_bytes())?;
        self.out.seek(SeekFrom::Start(end))?;
        self.at = end;
        self.entries.push(Entry {
            name: entry_name,
            crc,
            size,
            offset: offset as u32,
        });
        Ok(())
    }

    /// A 0-d or n-d array of `f32`.
    pub fn f32s(&mut self, name: &str, shape: &[usize], values: &[f32]) -> Result<(), NpzError> {
        self.array(name, Dtype::F32, shape, |w| {
            write_le(w, values, |v| v.to_le_bytes())
        })
    }

    pub fn i64s(&mut self, name: &str, shape: &[usize], values: &[i64]) -> Result<(), NpzError> {
        self.array(name, Dtype::I64, shape, |w| {
            write_le(w, values, |v| v.to_le_bytes())
        })
    }

    pub fn i32s(&mut self, name: &str, shape: &[usize], values: &[i32]) -> Result<(), NpzError> {
        self.array(name, Dtype::I32, shape, |w| {
            write_le(w, values, |v| v.to_le_bytes())
        })
    }

    pub fn u8s(&mut self, name: &str, shape: &[usize], values: &[u8]) -> Result<(), NpzError> {
        self.array(name, Dtype::U8, shape, |w| w.write_all(values))
    }

    pub fn bools(&mut self, name: &str, values: &[bool]) -> Result<(), NpzError> {
        self.array(name, Dtype::Bool, &[values.len()], |w| {
            write_le(w, values, |&b| [u8::from(b)])
        })
    }

    /// A 1-d unicode array (`<U{n}`, `n` the longest string's length in code points,
    /// at least 1 as numpy makes it).
    pub fn strings<S: AsRef<str>>(&mut self, name: &str, values: &[S]) -> Result<(), NpzError> {
        let width = values
            .iter()
            .map(|s| s.as_ref().chars().count())
            .max()
            .unwrap_or(0)
            .max(1);
        self.array(name, Dtype::Unicode(width), &[values.len()], |w| {
            let mut buf = Vec::with_capacity(4 * width);
            for s in values {
                buf.clear();
                for c in s.as_ref().chars() {
                    buf.extend_from_slice(&u32::from(c).to_le_bytes());
                }
                buf.resize(4 * width, 0);
                w.write_all(&buf)?;
            }
            Ok(())
        })
    }

    /// Writes the central directory and the end record; returns the output.
    pub fn finish(mut self) -> Result<W, NpzError> {
        let start = self.at;
        let mut dir = Vec::new();
        for e in &self.entries {
            dir.extend_from_slice(&CENTRAL_HEADER.to_le_bytes());
            dir.extend_from_slice(&VERSION_MADE_BY.to_le_bytes());
            dir.extend_from_slice(&common_fields(&e.name, e.crc, e.size));
            dir.extend_from_slice(&0u16.to_le_bytes()); // comment length
            dir.extend_from_slice(&0u16.to_le_bytes()); // disk number start
            dir.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
            dir.extend_from_slice(&EXTERNAL_ATTRIBUTES.to_le_bytes());
            dir.extend_from_slice(&e.offset.to_le_bytes());
            dir.extend_from_slice(e.name.as_bytes());
        }
        let count = u16::try_from(self.entries.len())
            .ok()
            .filter(|&n| n < u16::MAX)
            .ok_or(NpzError::TooManyEntries)?;
        if start + dir.len() as u64 > ZIP32_LIMIT {
            return Err(NpzError::DirectoryTooLarge);
        }
        let mut end = Vec::with_capacity(22);
        end.extend_from_slice(&END_OF_CENTRAL_DIRECTORY.to_le_bytes());
        end.extend_from_slice(&0u16.to_le_bytes()); // this disk
        end.extend_from_slice(&0u16.to_le_bytes()); // disk with the directory
        end.extend_from_slice(&count.to_le_bytes());
        end.extend_from_slice(&count.to_le_bytes());
        end.extend_from_slice(&(dir.len() as u32).to_le_bytes());
        end.extend_from_slice(&(start as u32).to_le_bytes());
        end.extend_from_slice(&0u16.to_le_bytes()); // comment length
        self.out.write_all(&dir)?;
        self.out.write_all(&end)?;
        self.out.flush()?;
        Ok(self.out)
    }
}

/// The fields a local and a central header share, from "version needed" through
/// "extra field length".
fn common_fields(name: &str, crc: u32, size: u32) -> Vec<u8> {
    let mut f = Vec::with_capacity(26);
    f.extend_from_slice(&VERSION_NEEDED.to_le_bytes());
    f.extend_from_slice(&0u16.to_le_bytes()); // flags
    f.extend_from_slice(&0u16.to_le_bytes()); // method: stored
    f.extend_from_slice(&DOS_TIME.to_le_bytes());
    f.extend_from_slice(&DOS_DATE.to_le_bytes());
    f.extend_from_slice(&crc.to_le_bytes());
    f.extend_from_slice(&size.to_le_bytes()); // compressed
    f.extend_from_slice(&size.to_le_bytes()); // uncompressed
    // Entry names are short ASCII (`features.npy`).
    f.extend_from_slice(&u16::try_from(name.len()).unwrap_or(u16::MAX).to_le_bytes());
    f.extend_from_slice(&0u16.to_le_bytes()); // extra field length
    f
}

fn local_header(name: &str, crc: u32, size: u32) -> Vec<u8> {
    let mut h = Vec::with_capacity(30 + name.len());
    h.extend_from_slice(&LOCAL_HEADER.to_le_bytes());
    h.extend_from_slice(&common_fields(name, crc, size));
    h.extend_from_slice(name.as_bytes());
    h
}

/// Writes `values` as little-endian bytes in chunks (no unsafe casts, no whole copy):
/// the body of an [`NpzWriter::array`] that streams from many slices.
pub fn write_le<T, const N: usize>(
    w: &mut dyn Write,
    values: &[T],
    bytes: impl Fn(&T) -> [u8; N],
) -> io::Result<()> {
    let mut buf = Vec::with_capacity(N * 8192);
    for chunk in values.chunks(8192) {
        buf.clear();
        for v in chunk {
            buf.extend_from_slice(&bytes(v));
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
            .collect()
    }

    /// What numpy 2.4's `np.save` writes for `np.arange(6, dtype='<f4').reshape(2, 3)`,
    /// `np.array(['l', 'theta'])` and `np.array(7, dtype='<i8')`.
    const NUMPY_F32_2X3: &str = "934e554d5059010076007b276465736372273a20273c6634272c2027666f727472616e5f6f72646572273a2046616c73652c20277368617065273a2028322c2033292c207d202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020200a000000000000803f0000004000004040000080400000a040";
    const NUMPY_U5: &str = "934e554d5059010076007b276465736372273a20273c5535272c2027666f727472616e5f6f72646572273a2046616c73652c20277368617065273a2028322c292c207d2020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020200a6c000000000000000000000000000000000000007400000068000000650000007400000061000000";
    const NUMPY_I64_0D: &str = "934e554d5059010076007b276465736372273a20273c6938272c2027666f727472616e5f6f72646572273a2046616c73652c20277368617065273a2028292c207d20202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020202020200a0700000000000000";

    fn u16_at(b: &[u8], at: usize) -> u16 {
        u16::from_le_bytes([b[at], b[at + 1]])
    }

    fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
    }

    /// Reads a stored zip the way a reader does (from the end record through the
    /// central directory to each local header), checking every CRC and size.
    fn entries(zip: &[u8]) -> Vec<(String, Vec<u8>)> {
        let eocd = zip.len() - 22;
        assert_eq!(u32_at(zip, eocd), END_OF_CENTRAL_DIRECTORY);
        let count = usize::from(u16_at(zip, eocd + 10));
        let dir_len = u32_at(zip, eocd + 12) as usize;
        let mut at = u32_at(zip, eocd + 16) as usize;
        assert_eq!(at + dir_len, eocd, "the directory ends at the end record");
        let mut out = Vec::new();
        for _ in 0..count {
            assert_eq!(u32_at(zip, at), CENTRAL_HEADER);
            assert_eq!(u16_at(zip, at + 10), 0, "stored");
            let crc = u32_at(zip, at + 16);
            let size = u32_at(zip, at + 20) as usize;
            assert_eq!(u32_at(zip, at + 24) as usize, size);
            let name_len = usize::from(u16_at(zip, at + 28));
            let local = u32_at(zip, at + 42) as usize;
            let name = String::from_utf8(zip[at + 46..at + 46 + name_len].to_vec()).expect("utf8");
            assert_eq!(u32_at(zip, local), LOCAL_HEADER);
            assert_eq!(
                zip[local + 4..local + 30],
                zip[at + 6..at + 32],
                "{name}: headers"
            );
            at += 46 + name_len;
            let data_at = local + 30 + name_len;
            let data = zip[data_at..data_at + size].to_vec();
            assert_eq!(crc32fast::hash(&data), crc, "{name}: CRC");
            out.push((name, data));
        }
        assert_eq!(at, eocd);
        out
    }

    #[test]
    fn npy_arrays_are_what_numpy_writes() {
        let mut zip = NpzWriter::new(io::Cursor::new(Vec::new()));
        zip.f32s("a", &[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
            .expect("f32");
        zip.strings("names", &["l", "theta"]).expect("strings");
        zip.i64s("version", &[], &[7]).expect("i64");
        let bytes = zip.finish().expect("finish").into_inner();
        let got = entries(&bytes);
        let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["a.npy", "names.npy", "version.npy"]);
        assert_eq!(got[0].1, hex(NUMPY_F32_2X3));
        assert_eq!(got[1].1, hex(NUMPY_U5));
        assert_eq!(got[2].1, hex(NUMPY_I64_0D));
    }

    #[test]
    fn headers_align_the_data_to_64_bytes() {
        for shape in [&[][..], &[0], &[5], &[123_456_789, 2, 10], &[1; 12]] {
            for dtype in [Dtype::F32, Dtype::Bool, Dtype::Unicode(17)] {
                let h = npy_header(dtype, shape);
                assert_eq!(h.len() % 64, 0, "{shape:?}");
                assert_eq!(usize::from(u16_at(&h, 8)), h.len() - 10);
                assert_eq!(h.last(), Some(&b'\n'));
            }
        }
    }

    #[test]
    fn the_same_arrays_give_the_same_bytes_and_a_wrong_length_is_an_error() {
        let write = || {
            let mut zip = NpzWriter::new(io::Cursor::new(Vec::new()));
            zip.bools("b", &[true, false, true]).expect("bools");
            zip.u8s("m", &[3], &[1, 0, 1]).expect("u8");
            zip.i32s("s", &[1], &[-3]).expect("i32");
            zip.finish().expect("finish").into_inner()
        };
        let a = write();
        assert_eq!(a, write());
        assert_eq!(entries(&a)[0].1[128..], [1, 0, 1]);
        let mut zip = NpzWriter::new(io::Cursor::new(Vec::new()));
        let err = zip
            .f32s("short", &[4], &[1.0, 2.0])
            .expect_err("short data")
            .to_string();
        assert!(err.contains("short") && err.contains("needs"), "{err}");
    }

    #[test]
    fn an_array_past_4_gib_is_refused_before_it_is_written() {
        let mut zip = NpzWriter::new(io::Cursor::new(Vec::new()));
        let err = zip
            .array("features", Dtype::F32, &[600_000_000, 2], |_| {
                panic!("no data may be asked for")
            })
            .expect_err("too big")
            .to_string();
        assert!(err.contains("features") && err.contains("4 GiB"), "{err}");
        assert!(zip.finish().expect("finish").into_inner().len() == 22);
    }
}
