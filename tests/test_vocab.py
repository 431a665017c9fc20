import io
import json

import pytest
import torch

from cgnet.vocab import PAD_ID, UNK_ID, Vocabulary, VocabularyError, tokenize


@pytest.mark.parametrize(("text", "tokens"), [
    ("Pass me the Pliers!", ["pass", "me", "the", "pliers"]),
    ("I'd like the cup, please.", ["i'd", "like", "the", "cup", "please"]),
    ("It\u2019s the 'mouse'", ["it's", "the", "mouse"]),
    ("a t-shirt;  two   spaces", ["a", "t", "shirt", "two", "spaces"]),
    ("", []),
])
def test_tokenize(text, tokens):
    assert tokenize(text) == tokens


def test_specials_and_order():
    v = Vocabulary(["the", "pass", "me", "the"])
    assert len(v) == 5
    assert v.words == ["me", "pass", "the"]
    assert v.encode("the")[0] == v.words.index("the") + 2
    assert PAD_ID == 0 and UNK_ID == 1


def test_round_trip_and_unknown():
    v = Vocabulary.from_texts(["Pass me the pliers.", "I'd like the cup"])
    ids = v.encode("Pass me the PLIERS, i'd")
    assert UNK_ID not in ids
    assert v.decode(ids) == "pass me the pliers i'd"
    assert v.encode("pass me the zebra")[-1] == UNK_ID
    assert v.decode(v.encode("pass me the zebra")) == "pass me the <unk>"
    assert v.decode([0, 0]) == ""


def test_batch_padding():
    v = Vocabulary.from_texts(["pass me the pliers"])
    ids, lengths = v.encode_batch(["pass me the pliers", "the pliers", ""])
    assert ids.shape == (3, 4) and ids.dtype.name == "int64"
    assert lengths.tolist() == [4, 2, 0]
    assert ids[1, 2:].tolist() == [PAD_ID, PAD_ID]
    assert v.encode_batch(["pass me the pliers"], max_len=2)[0].shape == (1, 2)


def test_dict_is_plain_json_and_round_trips():
    v = Vocabulary.from_texts(["pass me the pliers"])
    d = json.loads(json.dumps(v.to_dict()))
    assert Vocabulary.from_dict(d) == v


def test_bad_inputs():
    with pytest.raises(VocabularyError):
        Vocabulary(["two words"])
    with pytest.raises(VocabularyError):
        Vocabulary(["<unk>"])
    with pytest.raises(VocabularyError):
        Vocabulary.from_dict({"itos": ["a", "b"]})
    with pytest.raises(VocabularyError):
        Vocabulary.from_dict({"itos": ["<pad>", "<unk>", "b", "a"]})


def test_checkpoint_with_weights_only_load():
    v = Vocabulary.from_texts(["pass me the pliers", "i'd like the cup"])
    buf = io.BytesIO()
    torch.save({"vocab": v.to_dict(), "weights": torch.zeros(2)}, buf)
    buf.seek(0)
    loaded = torch.load(buf, weights_only=True)
    assert Vocabulary.from_dict(loaded["vocab"]) == v
