import dexforce_core.learn as learn


def test_every_exported_name_resolves():
    assert len(set(learn.__all__)) == len(learn.__all__)
    for name in learn.__all__:
        assert getattr(learn, name) is not None
