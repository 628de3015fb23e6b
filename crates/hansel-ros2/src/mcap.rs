//! rosbag2 recordings in MCAP, read and written: profile `ros2`, one schema per message
//! type (encoding `ros2msg`, the concatenated `.msg` definitions of
//! [`crate::schema::definition`]), channels of message encoding `cdr`, zstd chunks, a
//! summary with statistics and indexes (what `ros2 bag info`, `ros2 bag play` and
//! Foxglove read).
//!
//! [`BagReader`] streams a file record by record (a bag need not fit in memory);
//! [`BagFrames`] turns a bag's camera topics into [`RgbdFrame`]s with the same
//! [`Pairing`] the live node uses.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};

use ::mcap::records::Record;
use ::mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};
use hansel_core::tum::TumSequence;
use hansel_core::{Intrinsics, RgbdFrame, Stamp};

use crate::cdr::{CameraInfo, Header, Image, RosMessage};
use crate::error::{Result, Ros2Error};
use crate::pairing::{Pairing, Rejection, Stream};
use crate::schema;
use crate::Topics;

/// The frame id of the camera's images in the bags hansel writes (the Astra driver's
/// colour optical frame).
pub const CAMERA_FRAME: &str = "camera_color_optical_frame";

/// The MCAP profile of rosbag2 files.
pub const PROFILE: &str = "ros2";
/// Schema encoding of ROS 2 `.msg` definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// Message encoding of ROS 2 CDR.
pub const MESSAGE_ENCODING: &str = "cdr";

/// Writes a rosbag2 MCAP file.
pub struct BagWriter {
    path: PathBuf,
    w: ::mcap::Writer<BufWriter<File>>,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
}

impl BagWriter {
    pub fn create(path: &Path) -> Result<BagWriter> {
        let file = File::create(path).map_err(|e| Ros2Error::Io {
            path: path.to_owned(),
            source: e,
        })?;
        let w = ::mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("hansel-ros2 ", env!("CARGO_PKG_VERSION")))
            .compression(Some(::mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(path, e))?;
        Ok(BagWriter {
            path: path.to_owned(),
            w,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: HashMap::new(),
        })
    }

    /// The channel of `topic` carrying `M`, added if new ([`BagWriter::write`] adds
    /// channels on first use; this adds one before any message).
    pub fn add_channel<M: RosMessage>(&mut self, topic: &str) -> Result<u16> {
        if let Some(&c) = self.channels.get(topic) {
            return Ok(c);
        }
        let schema = match self.schemas.get(M::TYPE) {
            Some(&s) => s,
            None => {
                let text = schema::definition(M::TYPE)
                    .ok_or_else(|| Ros2Error::Param(format!("no definition of {}", M::TYPE)))?;
                let s = self
                    .w
                    .add_schema(M::TYPE, SCHEMA_ENCODING, text.as_bytes())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.schemas.insert(M::TYPE, s);
                s
            }
        };
        let c = self
            .w
            .add_channel(schema, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| mcap_err(&self.path, e))?;
        self.channels.insert(topic.to_owned(), c);
        Ok(c)
    }

    /// Writes `msg` on `topic`, logged (and published) at `time`.
    pub fn write<M: RosMessage>(&mut self, topic: &str, msg: &M, time: Stamp) -> Result<()> {
        let channel_id = self.add_channel::<M>(topic)?;
        let seq = self.sequence.entry(channel_id).or_insert(0);
        *seq = seq.wrapping_add(1);
        let t = time.0.max(0) as u64;
        let header = ::mcap::records::MessageHeader {
            channel_id,
            sequence: *seq,
            log_time: t,
            publish_time: t,
        };
        self.w
            .write_to_known_channel(&header, &msg.to_cdr())
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<()> {
        self.w.finish().map_err(|e| mcap_err(&self.path, e))?;
        Ok(())
    }
}

fn mcap_err(path: &Path, e: ::mcap::McapError) -> Ros2Error {
    Ros2Error::Mcap {
        path: path.to_owned(),
        source: e,
    }
}

/// One message of a bag.
#[derive(Clone, Debug)]
pub struct BagMessage {
    pub topic: String,
    /// The schema name (`sensor_msgs/msg/Image`).
    pub schema: String,
    pub message_encoding: String,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

#[derive(Clone, Debug)]
struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
}

/// Reads the messages of an MCAP file in file order, without loading it whole.
pub struct BagReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
    profile: Option<String>,
}

impl BagReader {
    pub fn open(path: &Path) -> Result<BagReader> {
        let file = File::open(path).map_err(|e| Ros2Error::Io {
            path: path.to_owned(),
            source: e,
        })?;
        Ok(BagReader {
            path: path.to_owned(),
            file,
            reader: LinearReader::new(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            profile: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header's profile, once the header has been read.
    pub fn profile(&self) -> Option<&str> {
        self.profile.as_deref()
    }

    /// The next message, `None` at the end of the file.
    pub fn next_message(&mut self) -> Result<Option<BagMessage>> {
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(None),
                Some(e) => e.map_err(|e| mcap_err(&self.path, e))?,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(n) => {
                    let buf = self.reader.insert(n);
                    let got = self.file.read(buf).map_err(|e| Ros2Error::Io {
                        path: self.path.clone(),
                        source: e,
                    })?;
                    self.reader.notify_read(got);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let record = ::mcap::parse_record(opcode, data).map_err(|e| mcap_err(&self.path, e))?;
            match record {
                Record::Header(h) => self.profile = Some(h.profile),
                Record::Schema { header, .. } => {
                    self.schemas.insert(header.id, header.name);
                }
                Record::Channel(c) => {
                    self.channels.insert(
                        c.id,
                        ChannelInfo {
                            topic: c.topic,
                            schema_id: c.schema_id,
                            message_encoding: c.message_encoding,
                        },
                    );
                }
                Record::Message { header, data } => {
                    let Some(c) = self.channels.get(&header.channel_id) else {
                        return Err(Ros2Error::Bag {
                            path: self.path.clone(),
                            what: format!(
                                "message on channel {} before its channel record",
                                header.channel_id
                            ),
                        });
                    };
                    return Ok(Some(BagMessage {
                        topic: c.topic.clone(),
                        schema: self.schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                        message_encoding: c.message_encoding.clone(),
                        log_time_ns: header.log_time,
                        data: data.into_owned(),
                    }));
                }
                _ => {}
            }
        }
    }
}

/// The frames of a bag's camera topics, in file order, paired as the live node pairs
/// them. Images that cannot be used are counted and described in
/// [`BagFrames::rejections`], not errors: a recording from a real robot has some.
pub struct BagFrames {
    reader: BagReader,
    topics: Topics,
    pairing: Pairing,
    camera: Intrinsics,
    rejections: Vec<Rejection>,
    done: bool,
}

impl BagFrames {
    /// Opens `path`; the camera is the first CameraInfo on `topics.info` (an error if
    /// there is none, or if it is unusable).
    pub fn open(path: &Path, topics: &Topics) -> Result<BagFrames> {
        let bag_err = |what: String| Ros2Error::Bag {
            path: path.to_owned(),
            what,
        };
        let mut scan = BagReader::open(path)?;
        let info = loop {
            match scan.next_message()? {
                None => {
                    return Err(bag_err(format!(
                        "no {} on {}",
                        CameraInfo::TYPE,
                        topics.info
                    )))
                }
                Some(m) if m.topic == topics.info => {
                    check_type(path, &m, CameraInfo::TYPE)?;
                    break CameraInfo::from_cdr(&m.data)?;
                }
                Some(_) => {}
            }
        };
        let mut pairing = Pairing::new();
        let camera = match pairing.set_info(&info) {
            Ok(Some(k)) => k,
            Ok(None) => return Err(bag_err("camera_info gave no camera".into())),
            Err(r) => return Err(bag_err(r.to_string())),
        };
        Ok(BagFrames {
            reader: BagReader::open(path)?,
            topics: topics.clone(),
            pairing,
            camera,
            rejections: Vec::new(),
            done: false,
        })
    }

    /// The camera the frames are of (a later CameraInfo of another camera is an error:
    /// one run of the odometry has one camera).
    pub fn camera(&self) -> Intrinsics {
        self.camera
    }

    pub fn rejections(&self) -> &[Rejection] {
        &self.rejections
    }

    fn next_frame(&mut self) -> Result<Option<RgbdFrame>> {
        while let Some(m) = self.reader.next_message()? {
            let path = self.reader.path();
            let stream = if m.topic == self.topics.color {
                Stream::Colour
            } else if m.topic == self.topics.depth {
                Stream::Depth
            } else if m.topic == self.topics.info {
                Stream::Info
            } else {
                continue;
            };
            if stream == Stream::Info {
                check_type(path, &m, CameraInfo::TYPE)?;
                match CameraInfo::from_cdr(&m.data) {
                    Ok(info) => match self.pairing.set_info(&info) {
                        Ok(None) => {}
                        Ok(Some(k)) => {
                            return Err(Ros2Error::Bag {
                                path: path.to_owned(),
                                what: format!(
                                    "the camera changes at {} ns (to {k:?})",
                                    m.log_time_ns
                                ),
                            })
                        }
                        Err(r) => self.rejections.push(r),
                    },
                    Err(e) => self.rejections.push(Rejection::Malformed {
                        stream,
                        what: e.to_string(),
                    }),
                }
                continue;
            }
            check_type(path, &m, Image::TYPE)?;
            let image = match Image::from_cdr(&m.data) {
                Ok(i) => i,
                Err(e) => {
                    self.rejections.push(Rejection::Malformed {
                        stream,
                        what: e.to_string(),
                    });
                    continue;
                }
            };
            match self.pairing.push(stream, image) {
                None => {}
                Some(Ok(f)) => return Ok(Some(f)),
                Some(Err(r)) => self.rejections.push(r),
            }
        }
        Ok(None)
    }
}

/// A topic of the wrong type or encoding is the user's mistake (`--color` naming the
/// depth topic, say): an error, not a rejection per message.
fn check_type(path: &Path, m: &BagMessage, want: &str) -> Result<()> {
    // rosbag2 names schemas `pkg/msg/Name`; accept `pkg/Name` too.
    let short = |s: &str| s.replace("/msg/", "/");
    if short(&m.schema) != short(want) || m.message_encoding != MESSAGE_ENCODING {
        return Err(Ros2Error::Bag {
            path: path.to_owned(),
            what: format!(
                "{}: schema {:?} in {:?}, expected {want} in cdr",
                m.topic, m.schema, m.message_encoding
            ),
        });
    }
    Ok(())
}

impl Iterator for BagFrames {
    type Item = Result<RgbdFrame>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_frame() {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// Writes the frames of a TUM RGB-D sequence as a bag of what the Astra driver
/// publishes: per frame CameraInfo, depth `16UC1` in whole millimetres (0 where there
/// is no return) and colour `rgb8`, stamped and logged at the frame's time. Returns the
/// number of frames.
pub fn bag_from_tum(seq: &TumSequence, path: &Path, topics: &Topics) -> Result<usize> {
    let k = seq.camera.intrinsics();
    let mut w = BagWriter::create(path)?;
    for i in 0..seq.len() {
        let f = seq.load(i).map_err(|e| Ros2Error::Bag {
            path: seq.dir.clone(),
            what: e.to_string(),
        })?;
        let header = Header::new(f.stamp, CAMERA_FRAME);
        w.write(
            &topics.info,
            &CameraInfo::pinhole(header.clone(), &k),
            f.stamp,
        )?;
        let mm: Vec<u8> = f
            .depth_m
            .iter()
            .flat_map(|&z| hansel_core::tum::metres_to_raw(z, 1000.0).to_le_bytes())
            .collect();
        let image = |encoding: &str, bpp: u32, data: Vec<u8>| Image {
            header: header.clone(),
            height: f.height,
            width: f.width,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: bpp * f.width,
            data,
        };
        w.write(&topics.depth, &image("16UC1", 2, mm), f.stamp)?;
        w.write(&topics.color, &image("rgb8", 3, f.rgb.clone()), f.stamp)?;
    }
    w.finish()?;
    Ok(seq.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cdr::Twist;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hansel-ros2-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    fn image(enc: &str, k: &Intrinsics, bpp: u32, t: Stamp, fill: u8) -> Image {
        Image {
            header: Header::new(t, "cam"),
            height: k.height,
            width: k.width,
            encoding: enc.into(),
            is_bigendian: 0,
            step: k.width * bpp,
            data: vec![fill; (k.width * k.height * bpp) as usize],
        }
    }

    #[test]
    fn written_bags_read_back_as_frames() {
        let path = tmp("frames.mcap");
        let k = Intrinsics {
            width: 8,
            height: 6,
            fx: 10.0,
            fy: 10.0,
            cx: 4.0,
            cy: 3.0,
        };
        let t = Topics::default();
        let mut w = BagWriter::create(&path).unwrap();
        for i in 0..5 {
            let s = Stamp::from_millis(50 * i);
            // Images before the first CameraInfo are still used (the camera is known
            // from the scan).
            w.write(&t.color, &image("rgb8", &k, 3, s, i as u8), s)
                .unwrap();
            w.write(&t.depth, &image("16UC1", &k, 2, s, 1), s).unwrap();
            w.write(&t.info, &CameraInfo::pinhole(Header::new(s, "cam"), &k), s)
                .unwrap();
            w.write(&t.cmd_vel, &Twist::ZERO, s).unwrap();
        }
        w.finish().unwrap();
        let frames = BagFrames::open(&path, &t).unwrap();
        assert_eq!(frames.camera(), k);
        let got: Vec<RgbdFrame> = frames.map(|f| f.unwrap()).collect();
        assert_eq!(got.len(), 5);
        assert_eq!(got[3].stamp, Stamp::from_millis(150));
        assert!(got[3].rgb.iter().all(|&v| v == 3));
        assert!(got[3].depth_m.iter().all(|&z| (z - 0.257).abs() < 1e-6));
        // The raw reader sees every message, with its schema.
        let mut r = BagReader::open(&path).unwrap();
        let mut n = 0;
        while let Some(m) = r.next_message().unwrap() {
            assert_eq!(m.message_encoding, "cdr");
            n += 1;
        }
        assert_eq!(n, 20);
        assert_eq!(r.profile(), Some("ros2"));
    }

    #[test]
    fn a_bag_without_camera_info_or_with_the_wrong_type_is_an_error() {
        let path = tmp("noinfo.mcap");
        let t = Topics::default();
        let mut w = BagWriter::create(&path).unwrap();
        w.write(&t.cmd_vel, &Twist::ZERO, Stamp(1)).unwrap();
        w.finish().unwrap();
        assert!(BagFrames::open(&path, &t).is_err());
        let path = tmp("wrongtype.mcap");
        let mut w = BagWriter::create(&path).unwrap();
        w.write(&t.info, &Twist::ZERO, Stamp(1)).unwrap();
        w.finish().unwrap();
        let e = BagFrames::open(&path, &t).err().unwrap().to_string();
        assert!(e.contains("expected sensor_msgs/msg/CameraInfo"), "{e}");
        // Not an MCAP file at all.
        let path = tmp("garbage.mcap");
        std::fs::write(&path, b"not a bag").unwrap();
        assert!(BagFrames::open(&path, &t).is_err());
        assert!(BagFrames::open(&tmp("missing.mcap"), &t).is_err());
    }
}
