//! Deserialization helpers that keep an error's path and position.
//!
//! serde's derived `Deserialize` for internally tagged (`#[serde(tag = "…")]`) and untagged
//! enums buffers the whole table before choosing the variant; an error inside it then loses
//! its path below the enum and its line. [`tagged_enum!`] instead reads the tag first and
//! deserializes the variant from the rest of the same table, so the file readers' path tracking
//! and the parsers' positions reach every field. A table whose tag comes after other fields
//! still loads: TOML documents are read with the tags moved first ([`tags_first`]); in JSON
//! those fields are buffered, and an error in one of them names its path (after the enum's) in
//! the message, at the line where the object ends.
//!
//! [`de_finite3`] and its list forms read fixed-size 3-vectors of exactly three numbers (TOML's
//! reader would otherwise drop extra elements silently).

use serde::de::value::{MapAccessDeserializer, StringDeserializer};
use serde::de::{
    self, DeserializeSeed, Deserializer, EnumAccess, IgnoredAny, MapAccess, SeqAccess,
    VariantAccess, Visitor,
};
use serde::{Deserialize, forward_to_deserialize_any};
use std::collections::VecDeque;
use std::fmt;
use std::marker::PhantomData;

/// An internally tagged enum deserialized tag first (see the module docs).
pub(crate) trait Tagged: Sized {
    /// The tag's key.
    const TAG: &'static str;
    /// What the enum's table is, for messages.
    const EXPECTING: &'static str;
    /// Deserializes the enum from an externally tagged view of the table (the derived
    /// deserializer of the enum's externally tagged twin, `#[serde(remote)]`).
    fn from_variant<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

/// Deserializes a [`Tagged`] enum from a table, tag first.
pub(crate) fn deserialize_tagged<'de, T: Tagged, D: Deserializer<'de>>(
    d: D,
) -> Result<T, D::Error> {
    struct TableVisitor<T>(PhantomData<T>);
    impl<'de, T: Tagged> Visitor<'de> for TableVisitor<T> {
        type Value = T;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str(T::EXPECTING)
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
            T::from_variant(TaggedTable {
                tag: T::TAG,
                map,
                buffered: VecDeque::new(),
                pending: None,
            })
        }
    }
    d.deserialize_map(TableVisitor(PhantomData))
}

/// A table being read as an enum: the tag is its variant, the other entries its contents.
struct TaggedTable<A> {
    tag: &'static str,
    map: A,
    /// Entries that came before the tag.
    buffered: VecDeque<(String, serde_json::Value)>,
    /// The buffered entry whose key was just returned.
    pending: Option<(String, serde_json::Value)>,
}

impl<'de, A: MapAccess<'de>> Deserializer<'de> for TaggedTable<A> {
    type Error = A::Error;
    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, A::Error> {
        visitor.visit_enum(self)
    }
    forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum
        identifier ignored_any
    }
}

impl<'de, A: MapAccess<'de>> EnumAccess<'de> for TaggedTable<A> {
    type Error = A::Error;
    type Variant = Self;
    fn variant_seed<S: DeserializeSeed<'de>>(
        mut self,
        seed: S,
    ) -> Result<(S::Value, Self), A::Error> {
        loop {
            let Some(key) = self.map.next_key::<String>()? else {
                return Err(de::Error::missing_field(self.tag));
            };
            if key == self.tag {
                let variant = self.map.next_value_seed(seed)?;
                return Ok((variant, self));
            }
            let value = self.map.next_value::<serde_json::Value>()?;
            self.buffered.push_back((key, value));
        }
    }
}

impl<'de, A: MapAccess<'de>> VariantAccess<'de> for TaggedTable<A> {
    type Error = A::Error;
    fn unit_variant(mut self) -> Result<(), A::Error> {
        match self.next_key::<String>()? {
            Some(key) => Err(de::Error::unknown_field(&key, &[])),
            None => Ok(()),
        }
    }
    fn newtype_variant_seed<S: DeserializeSeed<'de>>(self, seed: S) -> Result<S::Value, A::Error> {
        seed.deserialize(MapAccessDeserializer::new(self))
    }
    fn tuple_variant<V: Visitor<'de>>(self, _: usize, _: V) -> Result<V::Value, A::Error> {
        Err(de::Error::invalid_type(
            de::Unexpected::Map,
            &"a table (no tuple variants)",
        ))
    }
    fn struct_variant<V: Visitor<'de>>(
        self,
        _: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, A::Error> {
        visitor.visit_map(self)
    }
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for TaggedTable<A> {
    type Error = A::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        match self.buffered.pop_front() {
            Some((key, value)) => {
                let k = seed.deserialize(StringDeserializer::<A::Error>::new(key.clone()))?;
                self.pending = Some((key, value));
                Ok(Some(k))
            }
            None => self.map.next_key_seed(seed),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        let Some((key, value)) = self.pending.take() else {
            return self.map.next_value_seed(seed);
        };
        let mut track = serde_path_to_error::Track::new();
        seed.deserialize(serde_path_to_error::Deserializer::new(value, &mut track))
            .map_err(|e| {
                let below = track.path().to_string();
                let path = match below.as_str() {
                    "." | "?" | "" => key,
                    b if b.starts_with('[') => format!("{key}{b}"),
                    b => format!("{key}.{b}"),
                };
                de::Error::custom(format!("{path}: {e}"))
            })
    }
}

/// Defines an internally tagged enum whose `Deserialize` reads the tag first (see the module
/// docs). Serialization and the JSON Schema are serde's and schemars' for
/// `#[serde(tag = …)]`, with the attributes given; the deserializer is the derived one of an
/// externally tagged twin (`#[serde(remote)]`) fed the table without its tag.
macro_rules! tagged_enum {
    (
        tag = $tag:literal, remote = $remote:literal, expecting = $expecting:literal;
        $(#[$attr:meta])*
        pub enum $name:ident { $($body:tt)* }
    ) => {
        #[derive(serde::Serialize, schemars::JsonSchema)]
        $(#[$attr])*
        #[serde(tag = $tag)]
        pub enum $name { $($body)* }

        const _: () = {
            // The twin only carries the derived deserializer (schemars' derive accepts the
            // variants' `#[schemars]` attributes); it is never built.
            #[derive(serde::Deserialize, schemars::JsonSchema)]
            #[allow(dead_code)]
            $(#[$attr])*
            #[serde(remote = $remote)]
            enum Twin { $($body)* }

            impl $crate::model::de::Tagged for $name {
                const TAG: &'static str = $tag;
                const EXPECTING: &'static str = $expecting;
                fn from_variant<'de, D: serde::Deserializer<'de>>(
                    d: D,
                ) -> Result<Self, D::Error> {
                    Twin::deserialize(d)
                }
            }

            impl<'de> serde::Deserialize<'de> for $name {
                fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                    $crate::model::de::deserialize_tagged(d)
                }
            }
        };
    };
}
pub(crate) use tagged_enum;

/// Reads exactly three numbers.
struct Exact3;

impl<'de> Visitor<'de> for Exact3 {
    type Value = [f64; 3];
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of 3 numbers")
    }
    fn visit_seq<S: SeqAccess<'de>>(self, mut seq: S) -> Result<[f64; 3], S::Error> {
        let mut out = [0.0; 3];
        for (i, x) in out.iter_mut().enumerate() {
            *x = seq
                .next_element()?
                .ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        let mut n = 3;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            n += 1;
        }
        if n == 3 {
            Ok(out)
        } else {
            Err(de::Error::invalid_length(n, &self))
        }
    }
}

/// A 3-vector of exactly three finite numbers.
pub(crate) fn de_finite3<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = d.deserialize_tuple(3, Exact3)?;
    super::spec::finite3(&v).map_err(de::Error::custom)?;
    Ok(v)
}

/// An element of a list of 3-vectors.
struct Finite3([f64; 3]);

impl<'de> Deserialize<'de> for Finite3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        de_finite3(d).map(Finite3)
    }
}

/// A list of 3-vectors, each of exactly three finite numbers.
pub(crate) fn de_finite3_list<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    Ok(Vec::<Finite3>::deserialize(d)?
        .into_iter()
        .map(|v| v.0)
        .collect())
}

/// An optional list of 3-vectors, each of exactly three finite numbers.
pub(crate) fn de_opt_finite3_list<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<Option<Vec<[f64; 3]>>, D::Error> {
    Ok(Option::<Vec<Finite3>>::deserialize(d)?.map(|l| l.into_iter().map(|v| v.0).collect()))
}

/// The tags of the [`tagged_enum!`] enums (`type`, and `law` of the voltage laws).
const TAGS: [&str; 2] = ["type", "law"];

/// Moves the tag keys ([`TAGS`]) of every table of a parsed TOML document to the front, so that
/// tagged tables are read tag first whatever the order in the file.
pub(crate) fn tags_first(table: &mut toml::de::DeTable<'_>) {
    fn value(v: &mut toml::de::DeValue<'_>) {
        match v {
            toml::de::DeValue::Table(t) => tags_first(t),
            toml::de::DeValue::Array(items) => {
                items.iter_mut().for_each(|item| value(item.get_mut()));
            }
            _ => {}
        }
    }
    table.iter_mut().for_each(|(_, v)| value(v.get_mut()));
    if TAGS.iter().any(|tag| table.contains_key(*tag)) {
        let mut front = toml::map::Map::new();
        for tag in TAGS {
            if let Some((k, v)) = table.remove_entry(tag) {
                front.insert(k, v);
            }
        }
        front.extend(std::mem::take(table));
        *table = front;
    }
}

/// Checks a parsed TOML document for `nan` and `inf`: no scenario or model field takes them.
/// Returns the first one's path (`controller.tasks[1].kd`) and byte offset.
pub(crate) fn toml_non_finite(doc: &toml::de::DeTable<'_>) -> Option<(String, usize)> {
    fn walk(value: &toml::Spanned<toml::de::DeValue<'_>>, path: String) -> Option<(String, usize)> {
        match value.get_ref() {
            toml::de::DeValue::Float(f)
                if f.as_str().contains("nan") || f.as_str().contains("inf") =>
            {
                Some((path, value.span().start))
            }
            toml::de::DeValue::Array(items) => items
                .into_iter()
                .enumerate()
                .find_map(|(i, item)| walk(item, format!("{path}[{i}]"))),
            toml::de::DeValue::Table(t) => table(t, &path),
            _ => None,
        }
    }
    fn table(t: &toml::de::DeTable<'_>, path: &str) -> Option<(String, usize)> {
        t.iter().find_map(|(k, v)| {
            let key: &str = k.get_ref();
            let below = if path.is_empty() {
                key.to_string()
            } else {
                format!("{path}.{key}")
            };
            walk(v, below)
        })
    }
    table(doc, "")
}
