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
