//! The streaming XML reader: one pass over the file, element by element.

use std::io::Read;
use std::path::{Path, PathBuf};

use quick_xml::XmlVersion;
use quick_xml::events::{BytesStart, Event};

use crate::error::NetError;
use crate::model::{
    Connection, Edge, EdgeFunction, Junction, Lane, Location, Net, Phase, Point2, Request,
    Roundabout, TlLogic,
};

impl Net {
    /// Reads a `.net.xml` or gzip-compressed `.net.xml.gz` (detected by content).
    pub fn from_file(path: &Path) -> Result<Net, NetError> {
        let raw = std::fs::read(path).map_err(|source| NetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Net::from_file_bytes(&raw, path)
    }

    /// A file's bytes, plain or gzip-compressed (detected by content); `path` names it.
    pub fn from_file_bytes(raw: &[u8], path: &Path) -> Result<Net, NetError> {
        if raw.starts_with(&[0x1f, 0x8b]) {
            let mut out = Vec::with_capacity(raw.len().saturating_mul(8).min(1 << 28));
            flate2::read::MultiGzDecoder::new(raw)
                .read_to_end(&mut out)
                .map_err(|source| NetError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
            Net::from_bytes(&out, path)
        } else {
            Net::from_bytes(raw, path)
        }
    }

    /// Parses network XML held in memory; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Net, NetError> {
        Parser::new(bytes, origin).run()
    }
}

/// The largest coordinate, length or speed a network may hold, in metres (or m/s): far
/// beyond any real network (the Earth's circumference is 4·10⁷ m).
const MAX_MAGNITUDE: f64 = 1e9;

/// The attributes of one element, decoded.
struct Attrs {
    pairs: Vec<(String, String)>,
}

impl Attrs {
    fn get(&self, name: &str) -> Option<&str> {
        self.pairs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

struct Parser<'a> {
    bytes: &'a [u8],
    path: PathBuf,
    net: Net,
    /// Byte offset where the element being handled starts (for error positions).
    element_start: u64,
    element: String,
}

impl<'a> Parser<'a> {
    fn new(bytes: &'a [u8], origin: &Path) -> Self {
        Self {
            bytes,
            path: origin.to_path_buf(),
            net: Net::default(),
            element_start: 0,
            element: String::new(),
        }
    }

    fn line_column(&self, offset: u64) -> (usize, usize) {
        let end = usize::try_from(offset)
            .unwrap_or(usize::MAX)
            .min(self.bytes.len());
        let before = &self.bytes[..end];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let column = end
            - before
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(0, |p| p + 1)
            + 1;
        (line, column)
    }

    fn invalid(&self, message: impl Into<String>) -> NetError {
        let (line, column) = self.line_column(self.element_start);
        NetError::Invalid {
            path: self.path.clone(),
            line,
            column,
            element: self.element.clone(),
            message: message.into(),
        }
    }

    fn required<'b>(&self, attrs: &'b Attrs, name: &str) -> Result<&'b str, NetError> {
        attrs
            .get(name)
            .ok_or_else(|| self.invalid(format!("missing attribute `{name}`")))
    }

    fn number<T: std::str::FromStr>(&self, attrs: &Attrs, name: &str) -> Result<T, NetError> {
        let raw = self.required(attrs, name)?;
        self.parse_value(name, raw)
    }

    fn optional_number<T: std::str::FromStr>(
        &self,
        attrs: &Attrs,
        name: &str,
    ) -> Result<Option<T>, NetError> {
        attrs
            .get(name)
            .map(|raw| self.parse_value(name, raw))
            .transpose()
    }

    fn parse_value<T: std::str::FromStr>(&self, name: &str, raw: &str) -> Result<T, NetError> {
        raw.trim()
            .parse()
            .map_err(|_| self.invalid(format!("attribute `{name}`: `{raw}` is not a valid number")))
    }

    /// A coordinate, length or speed: finite and below `MAX_MAGNITUDE` (a larger value,
    /// though finite, overflows once squared in the geometry and turns lengths into NaN).
    fn finite(&self, name: &str, value: f64) -> Result<f64, NetError> {
        if !value.is_finite() {
            Err(self.invalid(format!("attribute `{name}` is not finite ({value})")))
        } else if value.abs() > MAX_MAGNITUDE {
            Err(self.invalid(format!(
                "attribute `{name}` is beyond ±{MAX_MAGNITUDE:e} ({value})"
            )))
        } else {
            Ok(value)
        }
    }

    /// A length, speed or width: finite and not negative (a negative lane length would
    /// run the lane's Frenet frame backwards).
    fn non_negative(&self, name: &str, value: f64) -> Result<f64, NetError> {
        let value = self.finite(name, value)?;
        if value < 0.0 {
            return Err(self.invalid(format!("attribute `{name}` is negative ({value})")));
        }
        Ok(value)
    }

    fn shape(&self, attrs: &Attrs, name: &str) -> Result<Vec<Point2>, NetError> {
        let Some(raw) = attrs.get(name) else {
            return Ok(Vec::new());
        };
        raw.split_whitespace()
            .map(|pair| {
                let mut coords = pair.split(',');
                let mut next = || -> Result<f64, NetError> {
                    let value = coords
                        .next()
                        .and_then(|c| c.parse::<f64>().ok())
                        .filter(|v| v.is_finite() && v.abs() <= MAX_MAGNITUDE)
                        .ok_or_else(|| {
                            self.invalid(format!("attribute `{name}`: bad point `{pair}`"))
                        })?;
                    Ok(value)
                };
                Ok([next()?, next()?])
            })
            .collect()
    }

    fn bits(&self, attrs: &Attrs, name: &str) -> Result<Vec<bool>, NetError> {
        let raw = self.required(attrs, name)?;
        // The file writes link j at character len-1-j (notes §2.1): reverse once here.
        raw.chars()
            .rev()
            .map(|c| match c {
                '0' => Ok(false),
                '1' => Ok(true),
                _ => Err(self.invalid(format!("attribute `{name}`: `{raw}` is not a bit string"))),
            })
            .collect()
    }

    fn run(mut self) -> Result<Net, NetError> {
        let mut reader = quick_xml::Reader::from_reader(self.bytes);
        reader.config_mut().check_end_names = true;
        let mut buf = Vec::new();
        let mut stack: Vec<String> = Vec::new();
        let mut saw_root = false;
        loop {
            let before = reader.buffer_position();
            let event = reader.read_event_into(&mut buf).map_err(|e| {
                let (line, column) = self.line_column(reader.error_position());
                NetError::Xml {
                    path: self.path.clone(),
                    line,
                    column,
                    message: e.to_string(),
                }
            })?;
            match event {
                Event::Start(start) => {
                    self.element_start = before;
                    let name = self.open(&start, &stack)?;
                    if stack.is_empty() {
                        saw_root = self.check_root(&name)?;
                    }
                    stack.push(name);
                }
                Event::Empty(start) => {
                    self.element_start = before;
                    let name = self.open(&start, &stack)?;
                    if stack.is_empty() {
                        saw_root = self.check_root(&name)?;
                    }
                }
                Event::End(_) => {
                    stack.pop();
                }
                Event::Eof => break,
                _ => {}
            }
            buf.clear();
        }
        if let Some(open) = stack.last() {
            return Err(NetError::Structure {
                path: self.path,
                message: format!("unexpected end of file inside <{open}> (the file is truncated)"),
            });
        }
        if !saw_root {
            return Err(NetError::Structure {
                path: self.path,
                message: "no <net> element: not a SUMO network file".into(),
            });
        }
        self.net.build_indices();
        Ok(self.net)
    }

    fn check_root(&self, name: &str) -> Result<bool, NetError> {
        if name == "net" {
            Ok(true)
        } else {
            Err(NetError::Structure {
                path: self.path.clone(),
                message: format!("root element is <{name}>, expected <net>"),
            })
        }
    }

    fn decode(&self, start: &BytesStart) -> Result<Attrs, NetError> {
        let mut pairs = Vec::new();
        for attr in start.attributes() {
            let attr = attr.map_err(|e| self.invalid(format!("bad attribute: {e}")))?;
            let key = attr.key.as_ref().to_owned();
            let value = attr
                .normalized_value(XmlVersion::Implicit1_0)
                .map_err(|e| self.invalid(format!("attribute `{key}`: {e}")))?
                .into_owned();
            pairs.push((key, value));
        }
        Ok(Attrs { pairs })
    }

    /// Handles one opening (or empty) element and returns its name.
    fn open(&mut self, start: &BytesStart, stack: &[String]) -> Result<String, NetError> {
        let name = start.name().as_ref().to_owned();
        self.element.clone_from(&name);
        let parent = stack.last().map(String::as_str);
        match (parent, name.as_str()) {
            (Some("net"), "location") => self.location(&self.decode(start)?)?,
            (Some("net"), "edge") => self.edge(&self.decode(start)?)?,
            (Some("edge"), "lane") => self.lane(&self.decode(start)?)?,
            (Some("net"), "junction") => self.junction(&self.decode(start)?)?,
            (Some("junction"), "request") => self.request(&self.decode(start)?)?,
            (Some("net"), "connection") => self.connection(&self.decode(start)?)?,
            (Some("net"), "tlLogic") => self.tl_logic(&self.decode(start)?)?,
            (Some("tlLogic"), "phase") => self.phase(&self.decode(start)?)?,
            (Some("net"), "roundabout") => self.roundabout(&self.decode(start)?)?,
            (None, _) => {}
            _ => *self.net.ignored_elements.entry(name.clone()).or_default() += 1,
        }
        Ok(name)
    }

    fn location(&mut self, a: &Attrs) -> Result<(), NetError> {
        let offset = self.numbers(a, "netOffset")?;
        let boundary = self.numbers(a, "convBoundary")?;
        self.net.location = Location {
            net_offset: [
                offset.first().copied().unwrap_or(0.0),
                offset.get(1).copied().unwrap_or(0.0),
            ],
            conv_boundary: [0, 1, 2, 3].map(|i| boundary.get(i).copied().unwrap_or(0.0)),
        };
        Ok(())
    }

    fn numbers(&self, a: &Attrs, name: &str) -> Result<Vec<f64>, NetError> {
        a.get(name)
            .unwrap_or("")
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| self.parse_value(name, s))
            .collect()
    }

    fn edge(&mut self, a: &Attrs) -> Result<(), NetError> {
        let function = match a.get("function").unwrap_or("normal") {
            "normal" | "" => EdgeFunction::Normal,
            "internal" => EdgeFunction::Internal,
            "connector" => EdgeFunction::Connector,
            "crossing" => EdgeFunction::Crossing,
            "walkingarea" => EdgeFunction::WalkingArea,
            other => return Err(self.invalid(format!("unknown edge function `{other}`"))),
        };
        self.net.edges.push(Edge {
            id: self.required(a, "id")?.to_owned(),
            function,
            from: a.get("from").map(str::to_owned),
            to: a.get("to").map(str::to_owned),
            priority: self.optional_number(a, "priority")?,
            lanes: Vec::new(),
        });
        Ok(())
    }

    fn lane(&mut self, a: &Attrs) -> Result<(), NetError> {
        let lane = Lane {
            id: self.required(a, "id")?.to_owned(),
            index: self.number(a, "index")?,
            speed: self.non_negative("speed", self.number(a, "speed")?)?,
            length: self.non_negative("length", self.number(a, "length")?)?,
            width: self.non_negative("width", self.optional_number(a, "width")?.unwrap_or(3.2))?,
            shape: self.shape(a, "shape")?,
            acceleration: a.get("acceleration") == Some("1"),
            allow: a.get("allow").map(str::to_owned),
            disallow: a.get("disallow").map(str::to_owned),
        };
        if lane.shape.len() < 2 {
            return Err(self.invalid(format!("lane `{}` has fewer than 2 shape points", lane.id)));
        }
        // The parent element was checked by `open`, so the list is not empty.
        match self.net.edges.last_mut() {
            Some(edge) => edge.lanes.push(lane),
            None => return Err(self.invalid("lane outside an edge")),
        }
        Ok(())
    }

    fn junction(&mut self, a: &Attrs) -> Result<(), NetError> {
        let list = |name: &str| -> Vec<String> {
            a.get(name)
                .unwrap_or("")
                .split_whitespace()
                .map(str::to_owned)
                .collect()
        };
        self.net.junctions.push(Junction {
            id: self.required(a, "id")?.to_owned(),
            kind: a.get("type").unwrap_or("unknown").to_owned(),
            x: self.finite("x", self.number(a, "x")?)?,
            y: self.finite("y", self.number(a, "y")?)?,
            inc_lanes: list("incLanes"),
            int_lanes: list("intLanes"),
            shape: self.shape(a, "shape")?,
            requests: Vec::new(),
        });
        Ok(())
    }

    fn request(&mut self, a: &Attrs) -> Result<(), NetError> {
        let request = Request {
            index: self.number(a, "index")?,
            response: self.bits(a, "response")?,
            foes: self.bits(a, "foes")?,
            cont: a.get("cont") == Some("1"),
        };
        // The parent element was checked by `open`, so the list is not empty.
        match self.net.junctions.last_mut() {
            Some(junction) => junction.requests.push(request),
            None => return Err(self.invalid("request outside a junction")),
        }
        Ok(())
    }

    fn connection(&mut self, a: &Attrs) -> Result<(), NetError> {
        self.net.connections.push(Connection {
            from: self.required(a, "from")?.to_owned(),
            to: self.required(a, "to")?.to_owned(),
            from_lane: self.number(a, "fromLane")?,
            to_lane: self.number(a, "toLane")?,
            via: a.get("via").map(str::to_owned),
            tl: a.get("tl").map(str::to_owned),
            // `linkIndex="-1"` marks a connection the signal does not control.
            link_index: self
                .optional_number::<i64>(a, "linkIndex")?
                .and_then(|i| usize::try_from(i).ok()),
            dir: a.get("dir").unwrap_or("").to_owned(),
            state: a.get("state").unwrap_or("").to_owned(),
        });
        Ok(())
    }

    fn tl_logic(&mut self, a: &Attrs) -> Result<(), NetError> {
        self.net.tl_logics.push(TlLogic {
            id: self.required(a, "id")?.to_owned(),
            kind: a.get("type").unwrap_or("static").to_owned(),
            program_id: a.get("programID").unwrap_or("0").to_owned(),
            offset: self.optional_number(a, "offset")?.unwrap_or(0.0),
            phases: Vec::new(),
        });
        Ok(())
    }

    fn phase(&mut self, a: &Attrs) -> Result<(), NetError> {
        let phase = Phase {
            duration: self.finite("duration", self.number(a, "duration")?)?,
            state: self.required(a, "state")?.to_owned(),
        };
        // The parent element was checked by `open`, so the list is not empty.
        match self.net.tl_logics.last_mut() {
            Some(logic) => logic.phases.push(phase),
            None => return Err(self.invalid("phase outside a tlLogic")),
        }
        Ok(())
    }

    fn roundabout(&mut self, a: &Attrs) -> Result<(), NetError> {
        let list = |name: &str| -> Vec<String> {
            a.get(name)
                .unwrap_or("")
                .split_whitespace()
                .map(str::to_owned)
                .collect()
        };
        self.net.roundabouts.push(Roundabout {
            nodes: list("nodes"),
            edges: list("edges"),
        });
        Ok(())
    }
}

impl Net {
    pub(crate) fn build_indices(&mut self) {
        for (e, edge) in self.edges.iter().enumerate() {
            self.edge_index.insert(edge.id.clone(), e);
            for (l, lane) in edge.lanes.iter().enumerate() {
                self.lane_index.insert(lane.id.clone(), (e, l));
            }
        }
        for (j, junction) in self.junctions.iter().enumerate() {
            self.junction_index.insert(junction.id.clone(), j);
        }
        for (c, connection) in self.connections.iter().enumerate() {
            self.outgoing
                .entry(connection.from_lane_id())
                .or_default()
                .push(c);
        }
    }
}
