//! The inputs a SUMO configuration (`.sumocfg`) names: its network, route and additional
//! files. Read with the same XML reader as networks, so comments, either quote style and
//! any element order are handled as SUMO handles them.

use quick_xml::events::Event;

/// What a `.sumocfg` tells the harness (file names as written, relative to the config).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SumoConfig {
    pub net_file: Option<String>,
    pub route_files: Vec<String>,
    pub additional_files: Vec<String>,
}

impl SumoConfig {
    /// Parses a configuration's text; an error says what is wrong and at which byte.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut reader = quick_xml::Reader::from_str(text);
        let mut config = SumoConfig::default();
        let mut root: Option<String> = None;
        loop {
            let position = reader.buffer_position();
            let event = reader
                .read_event()
                .map_err(|e| format!("malformed XML at byte {position}: {e}"))?;
            let element = match &event {
                Event::Start(e) | Event::Empty(e) => e,
                Event::Eof => break,
                _ => continue,
            };
            let name = element.name().as_ref().to_owned();
            if root.is_none() {
                if name != "configuration" && name != "sumoConfiguration" {
                    return Err(format!(
                        "the root element is <{name}>, not <configuration> or <sumoConfiguration>"
                    ));
                }
                root = Some(name);
                continue;
            }
            let target = match name.as_str() {
                "net-file" => None,
                "route-files" => Some(&mut config.route_files),
                "additional-files" => Some(&mut config.additional_files),
                _ => continue,
            };
            let value = value_of(element)
                .map_err(|e| format!("<{name}> at byte {position}: {e}"))?
                .ok_or_else(|| format!("<{name}> at byte {position} has no value"))?;
            let files = value
                .split([',', ' '])
                .map(str::trim)
                .filter(|f| !f.is_empty())
                .map(str::to_owned);
            match target {
                Some(list) => list.extend(files),
                None => config.net_file = files.into_iter().next(),
            }
        }
        if root.is_none() {
            return Err("no <configuration> or <sumoConfiguration> element".into());
        }
        Ok(config)
    }
}

/// The element's `value` attribute (SUMO also accepts the short `v`), unescaped.
fn value_of(element: &quick_xml::events::BytesStart<'_>) -> Result<Option<String>, String> {
    for attr in element.attributes() {
        let attr = attr.map_err(|e| e.to_string())?;
        if matches!(attr.key.as_ref(), "value" | "v") {
            let value = attr
                .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                .map_err(|e| e.to_string())?
                .into_owned();
            return Ok(Some(value));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_are_read_in_any_quoting_with_comments() {
        let cfg = r#"<?xml version="1.0"?>
            <!-- <net-file value="commented.net.xml"/> -->
            <configuration><input><net-file value="a.net.xml"/>
            <route-files value='r1.rou.xml, r2.rou.xml'/>
            <additional-files v="x.add.xml"/></input></configuration>"#;
        let c = SumoConfig::parse(cfg).expect("parse");
        assert_eq!(c.net_file.as_deref(), Some("a.net.xml"));
        assert_eq!(c.route_files, ["r1.rou.xml", "r2.rou.xml"]);
        assert_eq!(c.additional_files, ["x.add.xml"]);
    }

    #[test]
    fn shipped_root_name_and_missing_inputs() {
        let c =
            SumoConfig::parse("<sumoConfiguration><input/></sumoConfiguration>").expect("parse");
        assert_eq!(c, SumoConfig::default());
    }

    #[test]
    fn foreign_and_broken_files_are_errors() {
        assert!(
            SumoConfig::parse("<net/>")
                .expect_err("root")
                .contains("root element")
        );
        assert!(
            SumoConfig::parse("")
                .expect_err("empty")
                .contains("no <configuration>")
        );
        assert!(
            SumoConfig::parse("<configuration><net-file/></configuration>")
                .expect_err("no value")
                .contains("no value")
        );
        assert!(SumoConfig::parse("<configuration><net-file value=\"a</configuration>").is_err());
    }
}
