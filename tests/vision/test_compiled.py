"""The kernels are compiled once per installation: a stamp, a lock, a notice."""

import threading
import time

from kiel_drake.vision import compiled
from kiel_drake.vision.contours import extract_objects


def test_processes_starting_together_compile_once_and_say_so(tmp_path):
    runs, messages = [], []

    def compile_all():
        runs.append(threading.get_ident())
        time.sleep(0.3)  # the others arrive while this one holds the lock

    def worker():
        compiled.compile_once(tmp_path, "stamp.compiled", compile_all, log=messages.append)

    threads = [threading.Thread(target=worker) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(runs) == 1
    assert (tmp_path / "stamp.compiled").is_file()
    assert sum(m.startswith("compiling the vision kernels") for m in messages) == 1
    assert sum(m.startswith("waiting for another process") for m in messages) == 2
    # with the stamp there, nothing is compiled and nothing said
    messages.clear()
    assert not compiled.compile_once(tmp_path, "stamp.compiled", compile_all,
                                     log=messages.append)
    assert len(runs) == 1 and not messages


def test_a_failed_compile_writes_no_stamp_and_frees_the_lock(tmp_path):
    def broken():
        raise RuntimeError("no compiler")

    try:
        compiled.compile_once(tmp_path, "s.compiled", broken, log=lambda m: None)
    except RuntimeError:
        pass
    assert not (tmp_path / "s.compiled").is_file()
    assert compiled.compile_once(tmp_path, "s.compiled", lambda: None, log=lambda m: None)


def test_the_kernels_of_this_installation_are_stamped_after_use():
    from kiel_drake.vision import contour_kernels, recognition_kernels, turning_kernels
    from kiel_drake.vision.contours import warm_up_image
    from kiel_drake.vision.recognition import ModelLibrary, model_from_object, recognise

    objects = extract_objects(warm_up_image(False))
    library = ModelLibrary()
    library.add(model_from_object("first", objects[0]), warn=False)
    recognise(objects, library)  # has fetched the kernels of all three modules
    for kernels in (contour_kernels, turning_kernels, recognition_kernels):
        where = compiled._cache_directory(kernels)
        assert where is not None  # numba keeps its cache on disk in this checkout
        assert (where / compiled._stamp(kernels)).is_file(), kernels.__name__


def test_the_warm_up_scene_shows_its_four_objects_in_both_polarities():
    from kiel_drake.vision.contours import warm_up_image

    for bright in (True, False):
        assert len([o for o in extract_objects(warm_up_image(bright)) if o.whole]) == 4
