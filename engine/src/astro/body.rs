//! Bodies the engine knows, with their NAIF ids.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Body {
    SolarSystemBarycenter,
    Sun,
    EarthMoonBarycenter,
    Earth,
    Moon,
}

impl Body {
    pub const ALL: [Body; 5] =
        [Body::SolarSystemBarycenter, Body::Sun, Body::EarthMoonBarycenter, Body::Earth, Body::Moon];

    pub fn naif_id(self) -> i32 {
        match self {
            Body::SolarSystemBarycenter => 0,
            Body::Sun => 10,
            Body::EarthMoonBarycenter => 3,
            Body::Earth => 399,
            Body::Moon => 301,
        }
    }

    pub fn from_naif_id(id: i32) -> Option<Body> {
        Body::ALL.into_iter().find(|b| b.naif_id() == id)
    }

    pub fn name(self) -> &'static str {
        match self {
            Body::SolarSystemBarycenter => "ssb",
            Body::Sun => "sun",
            Body::EarthMoonBarycenter => "emb",
            Body::Earth => "earth",
            Body::Moon => "moon",
        }
    }
}

impl fmt::Display for Body {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown body {0:?} (known: ssb, sun, emb, earth, moon, or a NAIF id 0, 10, 3, 399, 301)")]
pub struct UnknownBody(pub String);

impl FromStr for Body {
    type Err = UnknownBody;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        let by_name = match lower.as_str() {
            "ssb" | "solar_system_barycenter" | "solar-system-barycenter" => Some(Body::SolarSystemBarycenter),
            "sun" => Some(Body::Sun),
            "emb" | "earth_moon_barycenter" | "earth-moon-barycenter" => Some(Body::EarthMoonBarycenter),
            "earth" => Some(Body::Earth),
            "moon" => Some(Body::Moon),
            _ => None,
        };
        by_name
            .or_else(|| lower.parse::<i32>().ok().and_then(Body::from_naif_id))
            .ok_or_else(|| UnknownBody(s.to_string()))
    }
}
