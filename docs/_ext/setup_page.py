# The set-up of a page's executed code, hidden on the page (included by pymdownx.snippets):
# float64, as the CLI and the tests use, and `show(fig)`, which puts a matplotlib figure into the
# page as a PNG image (base64 in an <img>, so the page carries its own figures).
import base64
import io

import jax

jax.config.update("jax_enable_x64", True)


def show(fig, alt="figure", dpi=110):
    from empowerment import plotting

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plotting.close(fig)
    data = base64.b64encode(buffer.getvalue()).decode("ascii")
    print(f'<img class="exec-figure" alt="{alt}" src="data:image/png;base64,{data}">')
