# Crop collector workbench: the Streamlit dashboard on port 8501.
FROM python:3.11-slim

# Chromium serves kaleido's server-side PNG export. --no-install-recommends leaves out
# chromium's recommended fonts-liberation (Arial-metric, in plotly's font stack), so it is named
# here, with fonts-dejavu-core, to render PNG text as on a full Debian install.
RUN apt-get update \
    && apt-get install -y --no-install-recommends chromium fonts-liberation fonts-dejavu-core \
    && rm -rf /var/lib/apt/lists/*

# Projects are kept in /data (a volume: mount one to keep them across containers); COLLECTOR_DB_URL
# may point at PostgreSQL instead (postgresql+psycopg://user:password@host/db).
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    BROWSER_PATH=/usr/bin/chromium \
    COLLECTOR_DB_URL=sqlite:////data/projects.sqlite

WORKDIR /app
COPY requirements.txt .
RUN pip install --no-cache-dir -r requirements.txt

COPY app.py pyproject.toml ./
COPY .streamlit ./.streamlit
COPY collector_model ./collector_model
COPY pages ./pages
COPY data ./data
# PYTHONDONTWRITEBYTECODE keeps a running container from writing them, so the modules are compiled here: else
# every command and every server start compiles them from source again (0.15-0.2 s of each validate).
RUN python -m compileall -q collector_model pages

RUN useradd --create-home --uid 10001 workbench && mkdir -p /data && chown -R workbench /app /data
USER workbench
VOLUME ["/data"]

EXPOSE 8501
HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import urllib.request, sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8501/_stcore/health', timeout=4).status != 200)"

CMD ["streamlit", "run", "app.py", "--server.headless=true", "--server.address=0.0.0.0", "--server.port=8501"]
