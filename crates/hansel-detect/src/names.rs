//! Class names: from the model's metadata when it has them (ultralytics writes
//! `names` into the ONNX metadata_props as a Python dict literal,
//! `{0: 'person', 1: 'bicycle', ...}`), else COCO's 80.

/// COCO's 80 class names in YOLOv8's order.
pub const COCO_NAMES: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

/// Parses ultralytics' `names` metadata: a Python dict literal with integer keys and
/// quoted string values (single or double quotes, backslash escapes). Returns the
/// names indexed by key, or `None` when the text is not such a dict or its keys are
/// not exactly `0..n`.
pub fn parse_names_dict(s: &str) -> Option<Vec<String>> {
    let mut p = s.trim().strip_prefix('{')?.strip_suffix('}')?.trim_start();
    let mut pairs: Vec<(usize, String)> = Vec::new();
    while !p.is_empty() {
        let colon = p.find(':')?;
        let key: usize = p[..colon].trim().parse().ok()?;
        p = p[colon + 1..].trim_start();
        let quote = p.chars().next().filter(|c| *c == '\'' || *c == '"')?;
        let mut value = String::new();
        let mut chars = p[1..].char_indices();
        let end = loop {
            let (i, c) = chars.next()?;
            match c {
                '\\' => value.push(chars.next()?.1),
                c if c == quote => break i + 2,
                c => value.push(c),
            }
        };
        pairs.push((key, value));
        p = p[end..].trim_start();
        if let Some(rest) = p.strip_prefix(',') {
            p = rest.trim_start();
        } else if !p.is_empty() {
            return None;
        }
    }
    pairs.sort_by_key(|(k, _)| *k);
    if pairs.iter().enumerate().any(|(i, (k, _))| i != *k) {
        return None;
    }
    Some(pairs.into_iter().map(|(_, v)| v).collect())
}

/// The names for a model with `classes` classes: the metadata's when they parse and
/// their count matches, else COCO's for 80 classes, else `class0`, `class1`, ...
pub fn class_names(metadata: Option<&str>, classes: usize) -> Vec<String> {
    if let Some(names) = metadata.and_then(parse_names_dict) {
        if names.len() == classes {
            return names;
        }
    }
    if classes == COCO_NAMES.len() {
        return COCO_NAMES.iter().map(|s| s.to_string()).collect();
    }
    (0..classes).map(|i| format!("class{i}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ultralytics_names() {
        let n =
            parse_names_dict("{0: 'person', 1: \"it's\", 2: 'a\\'b', 3: 'traffic light'}").unwrap();
        assert_eq!(n, ["person", "it's", "a'b", "traffic light"]);
        assert_eq!(parse_names_dict("{}").unwrap(), Vec::<String>::new());
        assert_eq!(parse_names_dict(" {1: 'b', 0: 'a',} ").unwrap(), ["a", "b"]);
    }

    #[test]
    fn rejects_what_is_not_a_names_dict() {
        for bad in [
            "",
            "[0, 1]",
            "{0: person}",
            "{0: 'a', 2: 'c'}",
            "{0: 'a' 1: 'b'}",
            "{0: 'unterminated}",
            "{x: 'a'}",
        ] {
            assert_eq!(parse_names_dict(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn falls_back_to_coco_then_to_numbers() {
        assert_eq!(class_names(None, 80)[0], "person");
        assert_eq!(class_names(Some("{0: 'cone'}"), 80)[79], "toothbrush");
        assert_eq!(class_names(Some("{0: 'cone'}"), 1), ["cone"]);
        assert_eq!(class_names(Some("garbage"), 2), ["class0", "class1"]);
    }
}
