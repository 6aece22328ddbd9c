"""The report document renders the same blocks as Markdown and as self-contained HTML."""

from ugvbench.report.document import Bullets, Document, Heading, Image, Paragraph, Table


def test_markdown_and_html_say_the_same(tmp_path):
    (tmp_path / "fig.png").write_bytes(b"\x89PNG fake")
    doc = Document()
    doc.add(
        Heading("Title", 1),
        Paragraph("a < b & c"),
        Bullets(["one", "two"]),
        Table(["x", "y|z"], [["1", "a|b"]]),
        Image("Fig", "fig.png", "the caption", ["fig.pdf"]),
    )
    md = doc.to_markdown()
    assert md.startswith("# Title\n\na &lt; b &amp; c\n\n- one\n- two\n")
    assert "| x | y\\|z |" in md and "| 1 | a\\|b |" in md
    assert "![Fig](fig.png)" in md and "*the caption* [PDF](fig.pdf)" in md
    page = doc.to_html(tmp_path, "t")
    assert "<h1>Title</h1>" in page and "a &lt; b &amp; c" in page
    assert "<li>two</li>" in page and "<td>a|b</td>" in page
    assert 'src="data:image/png;base64,iVBORyBmYWtl"' in page  # the PNG bytes, embedded
    assert '<a href="fig.pdf">PDF</a>' in page


def test_raw_html_from_spec_strings_is_escaped_in_markdown_too(tmp_path):
    (tmp_path / "f.png").write_bytes(b"\x89PNG")
    evil = '<script>alert(1)</script><img src=x onerror="alert(2)">'
    doc = Document()
    doc.add(Heading(evil), Paragraph(evil), Bullets([evil]), Table([evil], [[evil]]))
    doc.add(Image(evil, "f.png", evil))
    md, page = doc.to_markdown(), doc.to_html(tmp_path, evil)
    for text in (md, page):
        assert "<script>" not in text and "<img src=x" not in text
        assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text


HOSTILE = [
    "![t](//e.invalid/t.png)",  # a remote image, from a manifest's host name
    "[click](https://e.invalid) and <https://e.invalid>",
    "*em* _em_ **strong** `code` ~~struck~~ $x$ a|b",
    "# heading",
    "- item",
    "1. first",
    "> quoted",
    "http://e.invalid/x www.e.invalid",
    "line one\n\n    indented code\n[ref]: https://e.invalid",
    "back\\slash \\[x\\]",
]


def _render(md: str) -> str:
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark").enable(["table", "strikethrough"]).render(md)


def _shown(page: str) -> str:
    """What a reader sees: the rendered page's text, tags removed."""
    import html
    import re

    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", page)).split())


def test_markdown_metacharacters_from_manifests_render_as_typed(tmp_path):
    (tmp_path / "f.png").write_bytes(b"\x89PNG")
    doc = Document()
    for text in HOSTILE:
        doc.add(Heading(text), Paragraph(text), Bullets([text]), Table([text], [[text]]))
        doc.add(Image(text, "f.png", text))
    rendered = _render(doc.to_markdown())
    # the only markup is the document's own: headings, lists, tables, the figures
    assert rendered.count("<img") == len(HOSTILE) and 'src="f.png"' in rendered
    for tag in ("<a ", "<code", "<strong", "<s>", "<del", "<blockquote", "<ol", "<pre", "<h1"):
        assert tag not in rendered, tag
    assert rendered.count("<em>") == len(HOSTILE)  # the captions, and nothing else
    shown = _shown(rendered)
    for text in HOSTILE:
        # as typed (line breaks as spaces) in the heading, paragraph, item, two cells, caption
        assert shown.count(" ".join(text.split())) == 6, text
    page = doc.to_html(tmp_path, "t")  # the HTML page still shows each text as typed
    assert all(_shown(page).count(" ".join(text.split())) == 6 for text in HOSTILE)


def test_the_documents_own_markup_is_written_in_each_format(tmp_path):
    from ugvbench.report.document import Code, Strong, escape_markdown

    doc = Document()
    span = ("Read from ", Code("ugvbench report --results a|b `x`"), " and ", Strong("kept"))
    doc.add(Paragraph(span), Table(["verdict"], [[(Strong("supported"), ": 3 of 3 [ok]")]]))
    rendered = _render(doc.to_markdown())
    assert "<code>ugvbench report --results a|b `x`</code>" in rendered
    assert (
        "<strong>kept</strong>" in rendered
        and "<td><strong>supported</strong>: 3 of 3 [ok]" in rendered
    )
    page = doc.to_html(tmp_path, "t")
    assert "<code>ugvbench report --results a|b `x`</code>" in page
    assert "<td><strong>supported</strong>: 3 of 3 [ok]</td>" in page
    assert escape_markdown("G_bar [95% CI] (a)") == r"G\_bar \[95% CI\] (a)"


def test_a_hostile_host_name_in_a_manifest_is_plain_text_in_the_report():
    from types import SimpleNamespace

    from ugvbench.report.provenance import made_from

    manifest = {
        "versions": {"ugvbench": "0.1.0", "torch": "2", "numpy": "2", "python": "3"},
        "git_commit": "[c](//e.invalid)",
        "host": "![t](//e.invalid/t.png)",
        "ended": "2026-01-01T00:00:00",
    }
    res = SimpleNamespace(
        manifests=[manifest],
        other_scales={},
        scale="smoke",
        methods=lambda: ["maddpg"],
        seeds=lambda: {"maddpg": 1},
        budget=lambda: 16,
        available=True,
        failed=[],
    )
    doc = Document()
    doc.add(*made_from(SimpleNamespace(experiments={"x": res}, root="results/*r*")))
    rendered = _render(doc.to_markdown())
    assert "<img" not in rendered and "<a " not in rendered and "<em>" not in rendered
    shown = _shown(rendered)
    assert "hosts: ![t](//e.invalid/t.png)" in shown and "git commits: [c](//e.invalid)" in shown
    assert "Results folder: results/*r*." in shown
