//! Demand: Poisson arrivals per approach, routes by share, and one sampled vType per
//! vehicle, so gap acceptance differs between drivers (notes §4.2, gap-acceptance table).

use std::fmt::Write;

use serde::Serialize;

use crate::GenError;
use crate::families::Approach;
use crate::sample::Sampler;
use crate::spec::{DriverRanges, Range};

/// A driver parameter: vType attribute, spec field, default range, allowed bounds.
struct DriverParam {
    attribute: &'static str,
    field: &'static str,
    given: Option<Range>,
    default: [f64; 2],
    bounds: [f64; 2],
}

fn driver_params(d: &DriverRanges) -> Vec<DriverParam> {
    let p = |attribute, field, given, default, bounds| DriverParam {
        attribute,
        field,
        given,
        default,
        bounds,
    };
    vec![
        p("sigma", "sigma", d.sigma, [0.2, 0.7], [0.0, 1.0]),
        p("tau", "tau", d.tau, [0.8, 1.5], [0.3, 3.0]),
        p(
            "speedFactor",
            "speed_factor",
            d.speed_factor,
            [0.85, 1.15],
            [0.5, 1.5],
        ),
        p(
            "impatience",
            "impatience",
            d.impatience,
            [0.0, 0.5],
            [0.0, 1.0],
        ),
        p(
            "jmTimegapMinor",
            "jm_timegap_minor",
            d.jm_timegap_minor,
            [0.5, 2.0],
            [0.0, 5.0],
        ),
        p(
            "jmIgnoreFoeProb",
            "jm_ignore_foe_prob",
            d.jm_ignore_foe_prob,
            [0.0, 0.01],
            [0.0, 0.1],
        ),
        p(
            "lcCooperative",
            "lc_cooperative",
            d.lc_cooperative,
            [0.5, 1.0],
            [0.0, 1.0],
        ),
        p(
            "lcAssertive",
            "lc_assertive",
            d.lc_assertive,
            [0.8, 1.5],
            [0.1, 5.0],
        ),
        p("accel", "accel", d.accel, [2.2, 3.0], [0.5, 6.0]),
        p("decel", "decel", d.decel, [4.0, 5.0], [1.0, 9.0]),
    ]
}

/// What was written, for scenario.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemandStats {
    pub vehicles: usize,
    /// Vehicles per approach, in approach order.
    pub per_approach: Vec<(String, usize)>,
}

/// Writes the route file: explicit vehicles sorted by departure, each with its own vType.
pub fn routes_xml(
    approaches: &[Approach],
    drivers: &DriverRanges,
    duration_s: f64,
    s: &mut Sampler,
) -> Result<(String, DemandStats), GenError> {
    let params = driver_params(drivers);
    let mut bounds = Vec::with_capacity(params.len());
    for p in &params {
        let (lo, hi) = p
            .given
            .unwrap_or(Range::Span(p.default))
            .check(&format!("drivers.{}", p.field), p.bounds[0], p.bounds[1])?
            .bounds();
        bounds.push((lo, hi));
    }
    // (depart, approach, route) for every arrival of every approach.
    let mut arrivals: Vec<(f64, usize, usize)> = Vec::new();
    for (a, approach) in approaches.iter().enumerate() {
        if approach.rate_vph <= 0.0 {
            continue;
        }
        let shares: Vec<f64> = approach.routes.iter().map(|(_, share)| *share).collect();
        let mut t = s.exponential(approach.rate_vph / 3600.0);
        while t < duration_s {
            arrivals.push((t, a, s.weighted(&shares)));
            t += s.exponential(approach.rate_vph / 3600.0);
        }
    }
    arrivals.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));

    let mut out = String::from("<routes>\n");
    let mut per_approach = vec![0usize; approaches.len()];
    for (k, &(depart, a, r)) in arrivals.iter().enumerate() {
        let _ = write!(
            out,
            "    <vType id=\"d{k}\" vClass=\"passenger\" jmIgnoreFoeSpeed=\"3\""
        );
        for (p, &(lo, hi)) in params.iter().zip(&bounds) {
            let value = lo + (hi - lo) * s.unit();
            let _ = write!(out, " {}=\"{value:.3}\"", p.attribute);
        }
        out.push_str("/>\n");
        let approach = &approaches[a];
        let _ = writeln!(
            out,
            "    <vehicle id=\"{}.{}\" type=\"d{k}\" depart=\"{depart:.2}\" departLane=\"best\" departSpeed=\"max\"><route edges=\"{}\"/></vehicle>",
            approach.name,
            per_approach[a],
            approach.routes[r].0.join(" ")
        );
        per_approach[a] += 1;
    }
    out.push_str("</routes>\n");
    let stats = DemandStats {
        vehicles: arrivals.len(),
        per_approach: approaches
            .iter()
            .map(|a| a.name.clone())
            .zip(per_approach)
            .collect(),
    };
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn approach(rate: f64) -> Approach {
        Approach {
            name: "a".into(),
            rate_vph: rate,
            routes: vec![(vec!["e1".into()], 0.7), (vec!["e2".into()], 0.3)],
        }
    }

    #[test]
    fn poisson_counts_match_the_rate() {
        let mut s = Sampler::new(5);
        let (_, stats) = routes_xml(
            &[approach(360.0)],
            &DriverRanges::default(),
            36_000.0,
            &mut s,
        )
        .expect("demand");
        // 360 veh/h over 10 h: 3600 expected, sd 60.
        assert!((3400..3800).contains(&stats.vehicles), "{}", stats.vehicles);
    }

    #[test]
    fn departures_are_sorted_and_every_vehicle_has_its_own_type() {
        let mut s = Sampler::new(1);
        let (xml, stats) = routes_xml(
            &[approach(600.0), approach(300.0)],
            &DriverRanges::default(),
            600.0,
            &mut s,
        )
        .expect("demand");
        let departs: Vec<f64> = xml
            .split("depart=\"")
            .skip(1)
            .filter_map(|rest| rest.split('"').next()?.parse().ok())
            .collect();
        assert_eq!(departs.len(), stats.vehicles);
        assert!(departs.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(xml.matches("<vType ").count(), stats.vehicles);
    }

    #[test]
    fn a_driver_range_outside_bounds_names_the_field() {
        let drivers = DriverRanges {
            sigma: Some(Range::Span([0.5, 1.5])),
            ..DriverRanges::default()
        };
        let err = routes_xml(&[approach(100.0)], &drivers, 60.0, &mut Sampler::new(0))
            .map(|_| ())
            .expect_err("bad sigma");
        assert!(err.to_string().contains("drivers.sigma"), "{err}");
    }
}
