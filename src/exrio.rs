//! OpenEXR reading and writing shared by environment maps, G-buffers and rendered images
//! (docs/method.md §7), over the `exr` crate.
//!
//! Every layer is decoded to `f32` per channel (half and u32 samples are converted), row-major,
//! row 0 the top row of the data window (EXR's y axis points down).

use std::io::{Cursor, ErrorKind};
use std::path::Path;

use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, ReadChannels,
    ReadLayers, SmallVec, WritableImage,
};

use crate::error::{Error, Result};

/// The four bytes every OpenEXR file starts with.
pub(crate) const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// One decoded layer (an EXR part): its size and its channels, converted to `f32`.
pub(crate) struct ExrLayer {
    /// The part's `name` attribute, if it has one.
    pub name: Option<String>,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `(full channel name, width * height samples)`, in the file's (alphabetical) order.
    pub channels: Vec<(String, Vec<f32>)>,
}

impl ExrLayer {
    /// The samples of the channel named exactly `name`.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s.as_slice())
    }

    /// The channel names, comma separated (for messages).
    pub fn channel_list(&self) -> String {
        let names: Vec<&str> = self.channels.iter().map(|(n, _)| n.as_str()).collect();
        names.join(", ")
    }
}

/// Turns an `exr` error into the library's, naming the file; a short read is reported as a
/// truncated or corrupt file rather than as a bare I/O error.
fn exr_error(path: &Path, e: exr::error::Error) -> Error {
    match e {
        exr::error::Error::Io(io) if io.kind() == ErrorKind::UnexpectedEof => Error::file(
            path,
            "truncated or corrupt OpenEXR file (unexpected end of data)",
        ),
        exr::error::Error::Io(io) => Error::io(path, io),
        exr::error::Error::Invalid(m) => {
            Error::file(path, format!("truncated or corrupt OpenEXR file: {m}"))
        }
        exr::error::Error::NotSupported(m) => {
            Error::file(path, format!("unsupported OpenEXR content: {m}"))
        }
        exr::error::Error::Aborted => Error::file(path, "reading the OpenEXR file was aborted"),
    }
}

/// Reads every layer of the EXR at `path` (largest resolution level, flat data only).
///
/// The headers are read first so that a layer larger than `max_size` (columns, rows) is
/// rejected, naming its size, before any pixel memory is allocated. Reading is pedantic: a
/// missing or damaged chunk is an error, not a hole silently filled with zeros.
pub(crate) fn read_layers(path: &Path, max_size: Option<(usize, usize)>) -> Result<Vec<ExrLayer>> {
    // An empty file is said to be one (the exr crate reports "reference to missing bytes").
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if len == 0 {
        return Err(Error::file(path, "empty file"));
    }
    let meta = exr::meta::MetaData::read_from_file(path, true).map_err(|e| exr_error(path, e))?;
    if let Some((max_w, max_h)) = max_size {
        for header in &meta.headers {
            let size = header.layer_size;
            if size.0 > max_w || size.1 > max_h {
                return Err(Error::file(
                    path,
                    format!(
                        "image is {}x{}, above the maximum {max_w}x{max_h}",
                        size.0, size.1
                    ),
                ));
            }
        }
    }

    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .pedantic()
        .from_file(path)
        .map_err(|e| exr_error(path, e))?;

    let mut layers = Vec::with_capacity(image.layer_data.len());
    for layer in image.layer_data {
        let (width, height) = (layer.size.0, layer.size.1);
        let mut channels = Vec::with_capacity(layer.channel_data.list.len());
        for channel in layer.channel_data.list {
            let name = channel.name.to_string();
            let samples: Vec<f32> = match channel.sample_data {
                FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
                FlatSamples::F32(v) => v,
                FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
            };
            if samples.len() != width * height {
                return Err(Error::file(
                    path,
                    format!(
                        "channel {name} has {} samples for a {width}x{height} layer \
                         (subsampled channels are not supported)",
                        samples.len()
                    ),
                ));
            }
            channels.push((name, samples));
        }
        layers.push(ExrLayer {
            name: layer.attributes.layer_name.map(|t| t.to_string()),
            width,
            height,
            channels,
        });
    }
    Ok(layers)
}

/// Encodes one flat, scan-line, ZIP-compressed (lossless) layer of `width` x `height` with the
/// given channels into the bytes of an EXR file.
///
/// Panics if a channel's sample count is not `width * height` (a caller bug, not bad input).
pub(crate) fn encode(
    path: &Path,
    width: usize,
    height: usize,
    channels: Vec<(&str, FlatSamples)>,
) -> Result<Vec<u8>> {
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = channels
        .into_iter()
        .map(|(name, samples)| {
            assert_eq!(samples.len(), width * height, "channel {name} sample count");
            AnyChannel::new(name, samples)
        })
        .collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    let mut bytes = Cursor::new(Vec::new());
    Image::from_layer(layer)
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| match e {
            exr::error::Error::Io(io) => Error::io(path, io),
            other => Error::file(path, format!("could not encode OpenEXR: {other}")),
        })?;
    Ok(bytes.into_inner())
}
