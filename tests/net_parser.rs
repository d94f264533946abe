//! sumo-net against every network shipped with SUMO, an independent reader, and broken files.

use std::path::Path;
use std::process::Command;

use diabench_tests::support;
use sumo_net::{Net, NetError};

/// An independent count with Python's stdlib XML reader, by the same conventions.
const REFERENCE_COUNTS_PY: &str = r#"
import gzip, json, sys, xml.etree.ElementTree as ET
for path in sys.argv[1:]:
    raw = open(path, "rb").read()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    root = ET.fromstring(raw)
    edges = [e for e in root.findall("edge") if e.get("function") != "internal"]
    internal = {e.get("id") for e in root.findall("edge") if e.get("function") == "internal"}
    print(json.dumps({
        "path": path,
        "edges": len(edges),
        "lanes": sum(len(e.findall("lane")) for e in edges),
        "junctions": len([j for j in root.findall("junction") if j.get("type") != "internal"]),
        "connections": len([c for c in root.findall("connection") if c.get("from") not in internal]),
        "traffic_lights": len(root.findall("tlLogic")),
        "roundabouts": len(root.findall("roundabout")),
    }))
"#;

#[test]
fn every_shipped_network_parses_with_counts_matching_an_independent_reader() {
    let nets = support::shipped_nets();
    assert!(
        nets.len() >= 30,
        "expected the wheel's ~40 networks, found {}",
        nets.len()
    );
    assert!(nets.iter().any(|p| p.to_string_lossy().ends_with(".gz")));
    let output = Command::new(support::install().python())
        .arg("-c")
        .arg(REFERENCE_COUNTS_PY)
        .args(&nets)
        .output()
        .expect("run the reference reader");
    assert!(output.status.success(), "{}", support::stderr(&output));
    let reference: Vec<serde_json::Value> = support::stdout(&output)
        .lines()
        .map(|l| serde_json::from_str(l).expect("reference JSON"))
        .collect();
    assert_eq!(reference.len(), nets.len());
    for (path, expected) in nets.iter().zip(&reference) {
        let net = Net::from_file(path).unwrap_or_else(|e| panic!("{e}"));
        let ours = serde_json::to_value(net.summary()).expect("summary JSON");
        for key in [
            "edges",
            "lanes",
            "junctions",
            "connections",
            "traffic_lights",
            "roundabouts",
        ] {
            assert_eq!(ours[key], expected[key], "{key} of {}", path.display());
        }
    }
}

#[test]
fn hand_counted_networks() {
    // Counted by hand in the files (and with sumolib): (edges, lanes, junctions, tls, roundabouts).
    let sumo_home = support::install().sumo_home().to_path_buf();
    let cases = [
        ("tools/game/cross/cross.net.xml", (16, 22, 9, 1, 0)),
        ("tools/game/ramp/ramp.net.xml", (14, 23, 14, 1, 0)),
    ];
    for (relative, (edges, lanes, junctions, tls, roundabouts)) in cases {
        let s = Net::from_file(&sumo_home.join(relative))
            .expect(relative)
            .summary();
        assert_eq!(
            (
                s.edges,
                s.lanes,
                s.junctions,
                s.traffic_lights,
                s.roundabouts
            ),
            (edges, lanes, junctions, tls, roundabouts),
            "{relative}"
        );
    }
    // The stop-sign T of the SUMO notes: 6 edges, one lane each, 4 nodes, 6 movements.
    let t = Net::from_file(&support::fixture("t_priority_stop/scene.net.xml")).expect("T net");
    let s = t.summary();
    assert_eq!((s.edges, s.lanes, s.junctions, s.connections), (6, 6, 4, 6));
}

#[test]
fn link_order_via_chains_and_reversed_bits_on_the_stop_t() {
    let net = Net::from_file(&support::fixture("t_priority_stop/scene.net.xml")).expect("T net");
    let c = net.junction("C").expect("junction C");
    assert_eq!(c.kind, "priority_stop");
    let links = net.junction_links(c);
    assert_eq!(links.len(), c.requests.len());
    // incLanes = EC_0 SC_0 WC_0, each lane's connections in file order.
    let order: Vec<String> = links
        .iter()
        .map(|l| format!("{}->{}", l.from, l.to))
        .collect();
    assert_eq!(
        order,
        ["EC->CW", "EC->CS", "SC->CE", "SC->CW", "WC->CS", "WC->CE"]
    );
    // Minor approach S gets stop signs; the major left turn yields (`m`).
    let states: Vec<&str> = links.iter().map(|l| l.state.as_str()).collect();
    assert_eq!(states, ["M", "m", "s", "s", "M", "M"]);
    // The major left turn EC->CS waits inside the junction: a two-lane via chain.
    assert_eq!(net.via_chain(links[1]).len(), 2);
    assert!(c.requests[1].cont);
    // Bits are stored un-reversed: the left turn from S (link 3) yields to EC->CW (link 0).
    assert!(c.requests[3].response[0]);
    assert!(!c.requests[0].response[3]);
    // ...and every link's foes are symmetric.
    for (i, a) in c.requests.iter().enumerate() {
        for (j, b) in c.requests.iter().enumerate() {
            assert_eq!(a.foes[j], b.foes[i], "foes {i}/{j}");
        }
    }
}

#[test]
fn every_request_table_matches_its_link_count() {
    for path in support::shipped_nets() {
        let net = Net::from_file(&path).expect("parses");
        for j in net.junctions.iter().filter(|j| !j.requests.is_empty()) {
            assert_eq!(
                net.junction_links(j).len(),
                j.requests.len(),
                "junction {} of {}",
                j.id,
                path.display()
            );
        }
    }
}

fn parse_text(text: &str) -> Result<Net, NetError> {
    Net::from_bytes(text.as_bytes(), Path::new("broken.net.xml"))
}

#[test]
fn a_truncated_file_is_an_error_naming_the_file() {
    let full = std::fs::read_to_string(support::fixture("t_priority_stop/scene.net.xml"))
        .expect("read fixture");
    for cut in [full.len() / 3, full.len() / 2, full.len() - 10] {
        let cut = (0..=cut)
            .rev()
            .find(|&i| full.is_char_boundary(i))
            .unwrap_or(0);
        let err = parse_text(&full[..cut])
            .expect_err("truncated file must fail")
            .to_string();
        assert!(err.starts_with("broken.net.xml"), "{err}");
    }
}

#[test]
fn malformed_files_give_positioned_errors() {
    let cases = [
        (
            "<net>\n<edge id=\"a\">\n</lane>\n</net>",
            "broken.net.xml:3",
        ),
        (
            "<net>\n  <edge id=\"a\">\n    <lane id=\"a_0\" index=\"0\" speed=\"fast\" length=\"1\" shape=\"0,0 1,0\"/>\n  </edge>\n</net>",
            "broken.net.xml:3:5: <lane>: attribute `speed`: `fast` is not a valid number",
        ),
        (
            "<net>\n<edge id=\"a\"><lane id=\"a_0\" index=\"0\" speed=\"1\" length=\"1\" shape=\"0,0\"/></edge></net>",
            "fewer than 2 shape points",
        ),
        (
            "<net><junction id=\"j\" type=\"priority\" x=\"0\" y=\"0\"><request index=\"0\" response=\"0x\" foes=\"00\"/></junction></net>",
            "not a bit string",
        ),
        ("<routes/>", "root element is <routes>, expected <net>"),
        ("", "no <net> element"),
        (
            "<net><edge id=\"a\" function=\"teleporter\"/></net>",
            "unknown edge function",
        ),
        (
            "<net><edge id=\"a\"><lane id=\"a_0\" index=\"0\" speed=\"NaN\" length=\"1\" shape=\"0,0 1,0\"/></edge></net>",
            "attribute `speed` is not finite",
        ),
    ];
    for (text, expected) in cases {
        let err = parse_text(text).map(|_| ()).expect_err(text).to_string();
        assert!(
            err.contains(expected),
            "`{err}` should contain `{expected}`"
        );
    }
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let err = Net::from_file(Path::new("/nonexistent/x.net.xml")).expect_err("missing");
    assert!(matches!(err, NetError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/x.net.xml"));
}
