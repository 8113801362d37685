//! The bytes under a glTF document: the GLB container, buffers (GLB BIN chunk, base64 data
//! URIs, external files) and bounds-checked accessor reads.
//!
//! Every size the file declares is checked against the data that is actually there before
//! anything of that size is allocated or read, so a hostile length never allocates.

use crate::error::{Error, Result};
use glam::Vec3;
use gltf::accessor::{DataType, Dimensions};
use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

/// The most elements an accessor without a buffer view (zeros, plus sparse substitutions) may
/// declare: nothing in the file bounds its size.
const MAX_VIEWLESS_ELEMENTS: usize = 1 << 22;

const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// A little-endian `u32` at byte `at`, if the bytes are there.
fn le_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let word = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(word.try_into().ok()?))
}

/// A `.gltf` (JSON) or `.glb` (binary container) file split into its JSON and BIN chunk.
pub(super) struct Container<'a> {
    /// The JSON document.
    pub(super) json: &'a [u8],
    /// The GLB BIN chunk, if the file is a GLB and has one.
    pub(super) bin: Option<&'a [u8]>,
    /// True for a GLB.
    pub(super) is_glb: bool,
}

impl<'a> Container<'a> {
    /// Splits a GLB (glTF 2.0 §4.4) into its chunks; anything else is taken to be JSON.
    pub(super) fn split(bytes: &'a [u8]) -> Result<Self> {
        if bytes.is_empty() {
            return Err(Error::Gltf("the file is empty (0 bytes)".into()));
        }
        if !bytes.starts_with(b"glTF") {
            return Ok(Container {
                json: bytes,
                bin: None,
                is_glb: false,
            });
        }
        let glb = |message: String| Error::Gltf(format!("GLB: {message}"));
        let (Some(version), Some(length)) = (le_u32(bytes, 4), le_u32(bytes, 8)) else {
            return Err(glb(format!(
                "truncated: {} bytes, shorter than the 12-byte header",
                bytes.len()
            )));
        };
        if version != 2 {
            return Err(glb(format!("version {version} is not supported (only 2)")));
        }
        let length = length as usize;
        if length > bytes.len() {
            return Err(glb(format!(
                "truncated: the header declares {length} bytes but the file has only {}",
                bytes.len()
            )));
        }
        let Some(data) = bytes.get(12..length) else {
            return Err(glb(format!(
                "the header declares a total length of {length} bytes, less than the header"
            )));
        };
        let (mut json, mut bin) = (None, None);
        let mut pos = 0;
        while pos < data.len() {
            let at = 12 + pos;
            let (Some(chunk_length), Some(kind)) = (le_u32(data, pos), le_u32(data, pos + 4))
            else {
                return Err(glb(format!("truncated chunk header at byte {at}")));
            };
            let name = match kind {
                CHUNK_JSON => "JSON".to_owned(),
                CHUNK_BIN => "BIN".to_owned(),
                other => format!("unknown (type 0x{other:08x})"),
            };
            let start = pos + 8;
            let left = data.len().saturating_sub(start);
            let Some(chunk) = start
                .checked_add(chunk_length as usize)
                .and_then(|end| data.get(start..end))
            else {
                return Err(glb(format!(
                    "the {name} chunk at byte {at} declares {chunk_length} bytes, past the end \
                     of the file (only {left} bytes follow its header)"
                )));
            };
            match kind {
                CHUNK_JSON if pos == 0 => json = Some(chunk),
                _ if pos == 0 => {
                    return Err(glb(format!("the first chunk is {name}, not JSON")));
                }
                CHUNK_BIN if bin.is_none() => bin = Some(chunk),
                // Later and unknown chunks are ignored, as the specification says.
                _ => {}
            }
            pos = start + chunk.len();
        }
        let Some(json) = json else {
            return Err(glb("no JSON chunk".into()));
        };
        Ok(Container {
            json,
            bin,
            is_glb: true,
        })
    }
}

/// The data of every buffer of a document, each exactly its declared `byteLength` long.
pub(super) struct Buffers<'a> {
    data: Vec<Cow<'a, [u8]>>,
    /// Where external URIs resolve (none for a slice import).
    base: Option<std::path::PathBuf>,
}

impl<'a> Buffers<'a> {
    /// Loads every buffer, checking its declared length against the data before allocating.
    /// External URIs resolve against `base`; without one (a slice import) they are an error.
    pub(super) fn load(
        doc: &gltf::Document,
        container: &Container<'a>,
        base: Option<&Path>,
    ) -> Result<Self> {
        let mut data = Vec::new();
        for buffer in doc.buffers() {
            let i = buffer.index();
            let declared = buffer.length();
            let bytes = match buffer.source() {
                gltf::buffer::Source::Bin => {
                    let bin = match (container.is_glb, i, container.bin) {
                        (false, _, _) => {
                            return Err(Error::Gltf(format!(
                                "buffer {i} has no uri, and the file is not a GLB"
                            )));
                        }
                        (true, 0, Some(bin)) => bin,
                        (true, 0, None) => {
                            return Err(Error::Gltf(
                                "buffer 0 refers to the GLB BIN chunk, but the file has none"
                                    .into(),
                            ));
                        }
                        (true, _, _) => {
                            return Err(Error::Gltf(format!(
                                "buffer {i} has no uri; only buffer 0 may use the GLB BIN chunk"
                            )));
                        }
                    };
                    let Some(bytes) = bin.get(..declared) else {
                        return Err(Error::Gltf(format!(
                            "buffer {i}: byteLength {declared} exceeds the {} bytes of the GLB \
                             BIN chunk",
                            bin.len()
                        )));
                    };
                    Cow::Borrowed(bytes)
                }
                gltf::buffer::Source::Uri(uri) => Cow::Owned(load_uri(i, uri, declared, base)?),
            };
            data.push(bytes);
        }
        Ok(Buffers {
            data,
            base: base.map(Path::to_path_buf),
        })
    }

    /// The encoded bytes of an image: a buffer view, a base64 data URI or an external file
    /// (relative to the document); the problem in words where they cannot be had.
    pub(super) fn image_bytes(
        &self,
        image: &gltf::Image,
    ) -> std::result::Result<Cow<'_, [u8]>, String> {
        match image.source() {
            gltf::image::Source::View { view, .. } => self
                .view_bytes(&view, "image")
                .map(Cow::Borrowed)
                .map_err(|e| e.to_string()),
            gltf::image::Source::Uri { uri, .. } => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let (header, payload) = rest
                        .split_once(',')
                        .ok_or("its data URI has no ',' before the data")?;
                    if !header.ends_with(";base64") {
                        return Err("its data URI is not base64-encoded".into());
                    }
                    return base64_decode(payload).map(Cow::Owned);
                }
                let relative = uri
                    .strip_prefix("file://")
                    .or_else(|| uri.strip_prefix("file:"))
                    .unwrap_or(uri);
                if relative.contains(':') {
                    return Err(format!("uri \"{uri}\" has an unsupported scheme"));
                }
                let base = self.base.as_ref().ok_or_else(|| {
                    format!("external uri \"{uri}\" cannot be resolved when loading from bytes")
                })?;
                let decoded =
                    percent_decode(relative).ok_or("its uri has invalid percent-encoding")?;
                let path = base.join(decoded);
                std::fs::read(&path)
                    .map(Cow::Owned)
                    .map_err(|e| format!("{}: {e}", path.display()))
            }
        }
    }

    /// The bytes of a buffer view, checked to lie inside its buffer.
    fn view_bytes(&self, view: &gltf::buffer::View, what: &str) -> Result<&[u8]> {
        let b = view.buffer().index();
        let buffer = self.data.get(b).map_or(&[][..], |d| &d[..]);
        let (offset, length) = (view.offset(), view.length());
        offset
            .checked_add(length)
            .and_then(|end| buffer.get(offset..end))
            .ok_or_else(|| {
                Error::invalid(
                    what,
                    format!(
                        "its buffer view {} (byteOffset {offset}, byteLength {length}) runs past \
                         the end of buffer {b} ({} bytes)",
                        view.index(),
                        buffer.len()
                    ),
                )
            })
    }

    /// The accessor's elements, tightly packed, with sparse substitutions applied. Every range
    /// is checked before it is read: offset + (count − 1) × stride + element size must fit in
    /// the buffer view, and the view in its buffer.
    fn accessor_bytes(&self, acc: &gltf::Accessor, what: &str) -> Result<Vec<u8>> {
        let elem = acc.size();
        let count = acc.count();
        let too_big = || Error::invalid(what, format!("count {count} is too large"));
        let total = count.checked_mul(elem).ok_or_else(too_big)?;
        let mut out = match acc.view() {
            Some(view) => {
                let bytes = self.view_bytes(&view, what)?;
                let stride = view.stride().unwrap_or(elem);
                if stride < elem {
                    return Err(Error::invalid(
                        what,
                        format!(
                            "byteStride {stride} of buffer view {} is smaller than its \
                             {elem}-byte elements",
                            view.index()
                        ),
                    ));
                }
                let offset = acc.offset();
                let end = match count.checked_sub(1) {
                    None => Some(offset),
                    Some(last) => last
                        .checked_mul(stride)
                        .and_then(|x| x.checked_add(offset))
                        .and_then(|x| x.checked_add(elem)),
                };
                match end {
                    Some(end) if end <= bytes.len() => {}
                    _ => {
                        return Err(Error::invalid(
                            what,
                            format!(
                                "reads past the end of its buffer view {} ({} bytes): \
                                 byteOffset {offset} + {count} elements of {elem} bytes at \
                                 stride {stride}",
                                view.index(),
                                bytes.len()
                            ),
                        ));
                    }
                }
                let mut out = Vec::with_capacity(total);
                for k in 0..count {
                    let start = offset + k * stride;
                    let element = bytes.get(start..start + elem).ok_or_else(too_big)?;
                    out.extend_from_slice(element);
                }
                out
            }
            None if count > MAX_VIEWLESS_ELEMENTS => {
                return Err(Error::invalid(
                    what,
                    format!(
                        "has no buffer view and count {count}; at most \
                         {MAX_VIEWLESS_ELEMENTS} are supported"
                    ),
                ));
            }
            None => vec![0; total],
        };
        if let Some(sparse) = acc.sparse() {
            let n = sparse.count();
            let indices = sparse.indices();
            let index_size = match indices.index_type() {
                gltf::accessor::sparse::IndexType::U8 => 1,
                gltf::accessor::sparse::IndexType::U16 => 2,
                gltf::accessor::sparse::IndexType::U32 => 4,
            };
            let sparse_range = |view: &gltf::buffer::View, offset: usize, size: usize, part| {
                let bytes = self.view_bytes(view, what)?;
                n.checked_mul(size)
                    .and_then(|len| offset.checked_add(len))
                    .and_then(|end| bytes.get(offset..end))
                    .ok_or_else(|| {
                        Error::invalid(
                            what,
                            format!(
                                "its {n} sparse {part} run past the end of buffer view {} \
                                 ({} bytes) from byteOffset {offset}",
                                view.index(),
                                bytes.len()
                            ),
                        )
                    })
            };
            let index_bytes =
                sparse_range(&indices.view(), indices.offset(), index_size, "indices")?;
            let values = sparse.values();
            let value_bytes = sparse_range(&values.view(), values.offset(), elem, "values")?;
            for (k, (ib, value)) in index_bytes
                .chunks_exact(index_size)
                .zip(value_bytes.chunks_exact(elem))
                .enumerate()
            {
                let target = ib.iter().rev().fold(0usize, |a, &b| (a << 8) | b as usize);
                let slot = Some(target)
                    .filter(|&t| t < count)
                    .and_then(|t| out.get_mut(t * elem..(t + 1) * elem));
                let Some(slot) = slot else {
                    return Err(Error::invalid(
                        what,
                        format!("sparse index {k} is {target}, out of range for count {count}"),
                    ));
                };
                slot.copy_from_slice(value);
            }
        }
        Ok(out)
    }

    /// A VEC2 (TEXCOORD_n) or VEC3/VEC4 (COLOR_0, TANGENT) accessor of FLOAT, or of normalized
    /// UNSIGNED_BYTE / UNSIGNED_SHORT where `normalized_ok`, as vectors of `n` floats padded
    /// with `pad` to four (a VEC3 colour gets alpha 1).
    pub(super) fn read_floats(
        &self,
        acc: &gltf::Accessor,
        what: &str,
        dims: &[Dimensions],
        normalized_ok: bool,
        pad: f32,
    ) -> Result<Vec<[f32; 4]>> {
        let n = match acc.dimensions() {
            d if !dims.contains(&d) => 0,
            Dimensions::Vec2 => 2,
            Dimensions::Vec3 => 3,
            Dimensions::Vec4 => 4,
            _ => 0,
        };
        let size = match acc.data_type() {
            DataType::F32 => 4,
            DataType::U8 if normalized_ok && acc.normalized() => 1,
            DataType::U16 if normalized_ok && acc.normalized() => 2,
            _ => 0,
        };
        if n == 0 || size == 0 {
            return Err(Error::invalid(
                what,
                format!(
                    "must be {dims:?} of FLOAT{}, found {:?} of {:?}{}",
                    if normalized_ok {
                        " or normalized UNSIGNED_BYTE / UNSIGNED_SHORT"
                    } else {
                        ""
                    },
                    acc.dimensions(),
                    acc.data_type(),
                    if acc.normalized() {
                        " (normalized)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        let bytes = self.accessor_bytes(acc, what)?;
        let value = |w: &[u8]| match size {
            4 => f32::from_le_bytes([w[0], w[1], w[2], w[3]]),
            2 => f32::from(u16::from_le_bytes([w[0], w[1]])) / 65535.0,
            _ => f32::from(w[0]) / 255.0,
        };
        Ok(bytes
            .chunks_exact(n * size)
            .map(|e| std::array::from_fn(|k| if k < n { value(&e[k * size..]) } else { pad }))
            .collect())
    }

    /// A VEC3 FLOAT accessor (POSITION, NORMAL).
    pub(super) fn read_vec3(&self, acc: &gltf::Accessor, what: &str) -> Result<Vec<Vec3>> {
        if acc.data_type() != DataType::F32 || acc.dimensions() != Dimensions::Vec3 {
            return Err(Error::invalid(
                what,
                format!(
                    "must be VEC3 of FLOAT, found {:?} of {:?}",
                    acc.dimensions(),
                    acc.data_type()
                ),
            ));
        }
        let bytes = self.accessor_bytes(acc, what)?;
        let floats: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|w| f32::from_le_bytes([w[0], w[1], w[2], w[3]]))
            .collect();
        Ok(floats.chunks_exact(3).map(Vec3::from_slice).collect())
    }

    /// A SCALAR accessor of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT (indices).
    pub(super) fn read_indices(&self, acc: &gltf::Accessor, what: &str) -> Result<Vec<u32>> {
        let size = match (acc.dimensions(), acc.data_type()) {
            (Dimensions::Scalar, DataType::U8) => 1,
            (Dimensions::Scalar, DataType::U16) => 2,
            (Dimensions::Scalar, DataType::U32) => 4,
            (dims, ty) => {
                return Err(Error::invalid(
                    what,
                    format!(
                        "indices must be SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or \
                         UNSIGNED_INT, found {dims:?} of {ty:?}"
                    ),
                ));
            }
        };
        let bytes = self.accessor_bytes(acc, what)?;
        Ok(bytes
            .chunks_exact(size)
            .map(|w| w.iter().rev().fold(0u32, |a, &b| (a << 8) | u32::from(b)))
            .collect())
    }
}

/// Loads a buffer from a data URI or an external file, `declared` bytes long.
fn load_uri(i: usize, uri: &str, declared: usize, base: Option<&Path>) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((header, payload)) = rest.split_once(',') else {
            return Err(Error::Gltf(format!(
                "buffer {i}: its data URI has no ',' before the data"
            )));
        };
        if !header.ends_with(";base64") {
            return Err(Error::Gltf(format!(
                "buffer {i}: its data URI (\"data:{header},…\") is not base64-encoded"
            )));
        }
        let most = base64_decoded_max(payload.len());
        if declared > most {
            return Err(Error::Gltf(format!(
                "buffer {i}: byteLength {declared} exceeds the at most {most} bytes its data URI \
                 holds"
            )));
        }
        let mut data = base64_decode(payload).map_err(|problem| {
            Error::Gltf(format!(
                "buffer {i}: invalid base64 in its data URI: {problem}"
            ))
        })?;
        if data.len() < declared {
            return Err(Error::Gltf(format!(
                "buffer {i}: byteLength {declared} exceeds the {} bytes of its data URI",
                data.len()
            )));
        }
        data.truncate(declared);
        return Ok(data);
    }
    let relative = match uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
    {
        Some(path) => path,
        None if uri.contains(':') => {
            return Err(Error::Gltf(format!(
                "buffer {i}: uri \"{uri}\" has an unsupported scheme (only data: URIs and file \
                 paths are)"
            )));
        }
        None => uri,
    };
    let Some(base) = base else {
        return Err(Error::Gltf(format!(
            "buffer {i}: external uri \"{uri}\" cannot be resolved when loading from bytes (no \
             base directory); load the file by path instead"
        )));
    };
    let Some(decoded) = percent_decode(relative) else {
        return Err(Error::Gltf(format!(
            "buffer {i}: uri \"{uri}\" has invalid percent-encoding"
        )));
    };
    let path = base.join(decoded);
    let io = |source| Error::Io {
        path: path.clone(),
        source,
    };
    let file = std::fs::File::open(&path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if declared as u64 > size {
        return Err(Error::Gltf(format!(
            "buffer {i} (\"{uri}\"): byteLength {declared} exceeds the file's {size} bytes"
        )));
    }
    let mut data = Vec::with_capacity(declared);
    file.take(declared as u64)
        .read_to_end(&mut data)
        .map_err(io)?;
    if data.len() < declared {
        return Err(Error::Gltf(format!(
            "buffer {i} (\"{uri}\"): the file ended after {} of {declared} bytes",
            data.len()
        )));
    }
    Ok(data)
}

/// The most bytes a base64 text of `len` characters can decode to.
fn base64_decoded_max(len: usize) -> usize {
    len / 4 * 3 + (len % 4) * 3 / 4
}

/// Decodes standard (or URL-safe) base64, padding optional. The error names the first bad
/// character and its position.
fn base64_decode(text: &str) -> std::result::Result<Vec<u8>, String> {
    let bytes = text.as_bytes();
    let body = bytes
        .strip_suffix(b"==")
        .or_else(|| bytes.strip_suffix(b"="));
    let body = body.unwrap_or(bytes);
    let mut out = Vec::with_capacity(base64_decoded_max(body.len()));
    let (mut acc, mut bits) = (0u32, 0u32);
    for (pos, &c) in body.iter().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => {
                let shown = if c.is_ascii_graphic() {
                    format!("'{}'", c as char)
                } else {
                    format!("byte 0x{c:02x}")
                };
                return Err(format!("{shown} at character {pos} is not a base64 digit"));
            }
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    if body.len() % 4 == 1 {
        return Err(format!(
            "{} digits is not a valid base64 length (one digit too many)",
            body.len()
        ));
    }
    Ok(out)
}

/// Decodes `%XX` escapes of a relative URI into a path; `None` for bad escapes or non-UTF-8.
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while let Some(&c) = bytes.get(k) {
        if c == b'%' {
            let hex = std::str::from_utf8(bytes.get(k + 1..k + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            k += 3;
        } else {
            out.push(c);
            k += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_padded_unpadded_and_rejects_bad_digits() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbG8").unwrap(), b"hello");
        assert_eq!(base64_decode("").unwrap(), b"");
        assert_eq!(base64_decode("AAAA").unwrap(), [0, 0, 0]);
        let err = base64_decode("aGV!bG8=").unwrap_err();
        assert!(err.contains("'!' at character 3"), "{err}");
        assert!(base64_decode("aGVsb").is_err());
        for len in 0..64 {
            let text = "A".repeat(len);
            if let Ok(d) = base64_decode(&text) {
                assert!(d.len() <= base64_decoded_max(len));
            }
        }
    }

    #[test]
    fn percent_decoding_handles_escapes_and_rejects_bad_ones() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Some("a b.bin"));
        assert_eq!(percent_decode("plain.bin").as_deref(), Some("plain.bin"));
        assert_eq!(percent_decode("bad%2"), None);
        assert_eq!(percent_decode("bad%zz"), None);
        assert_eq!(percent_decode("%ff"), None);
    }

    fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&0u32.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(json);
        if let Some(bin) = bin {
            out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(bin);
        }
        let len = out.len() as u32;
        out[8..12].copy_from_slice(&len.to_le_bytes());
        out
    }

    #[test]
    fn glb_splits_into_json_and_bin() {
        let file = glb(b"{}  ", Some(&[1, 2, 3, 4]));
        let c = Container::split(&file).unwrap();
        assert!(c.is_glb);
        assert_eq!(c.json, b"{}  ");
        assert_eq!(c.bin, Some(&[1u8, 2, 3, 4][..]));
    }

    #[test]
    fn glb_header_lengths_are_checked() {
        let mut file = glb(b"{}  ", None);
        file[8..12].copy_from_slice(&4u32.to_le_bytes());
        let err = Container::split(&file).err().unwrap().to_string();
        assert!(err.contains("less than the header"), "{err}");
        assert!(Container::split(b"glTF\x02\0").is_err());
        let mut file = glb(b"{}  ", None);
        file[12..16].copy_from_slice(&400u32.to_le_bytes());
        let err = Container::split(&file).err().unwrap().to_string();
        assert!(err.contains("JSON chunk"), "{err}");
        assert!(Container::split(b"").is_err());
    }
}
