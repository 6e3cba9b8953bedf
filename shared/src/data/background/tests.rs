use super::*;

fn temp(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadvtc-background-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("values.bin")
}

fn le(v: &u32, w: &mut dyn Write) -> std::io::Result<()> {
    w.write_all(&v.to_le_bytes())
}

fn values_in(path: &Path) -> Vec<u32> {
    std::fs::read(path).unwrap().chunks(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect()
}

#[test]
fn everything_pushed_is_in_the_file_in_order_after_finish_and_the_ring_goes() {
    let path = temp("order");
    let file = File::create(&path).unwrap();
    let mut out = Background::<u32>::new(file, path.clone(), "test:u32", Box::new(le)).unwrap();
    let ring = out.ring_path().to_path_buf();
    assert!(ring.exists());
    // More than the ring holds, and a partial last wake-up.
    let n = 3 * CAPACITY as u32 + 7;
    for k in 0..n {
        out.push(k).unwrap();
    }
    out.finish().unwrap();
    assert_eq!(values_in(&path), (0..n).collect::<Vec<_>>());
    assert!(!ring.exists(), "a finished writer leaves no ring");
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn a_writer_that_fails_is_an_error_at_the_loop_not_a_hang() {
    let path = temp("fail");
    let file = File::create(&path).unwrap();
    let mut out = Background::<u32>::new(
        file,
        path.clone(),
        "test:u32",
        Box::new(|_, _| Err(std::io::Error::other("disk full"))),
    )
    .unwrap();
    let ring = out.ring_path().to_path_buf();
    let mut failed = None;
    for k in 0..4 * CAPACITY as u32 {
        if let Err(e) = out.push(k) {
            failed = Some(e);
            break;
        }
    }
    assert_eq!(failed.expect("the loop learns of it").to_string(), "disk full");
    drop(out);
    assert!(ring.exists(), "what was not written stays in the ring");
    std::fs::remove_file(ring).unwrap();
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn a_second_writer_of_the_same_file_is_refused_while_the_first_lives() {
    let path = temp("twice");
    let mut first =
        Background::<u32>::new(File::create(&path).unwrap(), path.clone(), "test:u32", Box::new(le)).unwrap();
    let e = Background::<u32>::new(File::create(&path).unwrap(), path.clone(), "test:u32", Box::new(le))
        .err()
        .expect("refused");
    assert!(e.to_string().contains("being written by another live process"), "{e}");
    first.finish().unwrap();
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn the_ring_path_is_one_per_file_whatever_the_spelling() {
    let path = temp("spelling");
    let dotted = path.parent().unwrap().join(".").join("values.bin");
    assert_eq!(ring_path(&path), ring_path(&dotted));
    assert_ne!(ring_path(&path), ring_path(&path.with_file_name("other.bin")));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}
