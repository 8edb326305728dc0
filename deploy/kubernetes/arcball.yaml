# arcball-render on Kubernetes, as the cluster bed runs it (tests/cluster/bed.py): PostgreSQL,
# an S3 gateway (versitygw), a Dask scheduler, two API nodes and two workers.
# Untested here: no cluster runs on the development machines (see the README).
#
#   kubectl create namespace arcball
#   kubectl -n arcball create secret generic arcball \
#     --from-literal=db-password=... --from-literal=s3-key=... --from-literal=s3-secret=...
#   kubectl -n arcball apply -f deploy/kubernetes/arcball.yaml
#
# The image is the repository's Dockerfile, pushed where the cluster pulls from; set it below.
# Point an Ingress at the `api` Service: its pods are ready when GET /readyz answers 200.
apiVersion: apps/v1
kind: StatefulSet
metadata: {name: db}
spec:
  serviceName: db
  replicas: 1
  selector: {matchLabels: {app: db}}
  template:
    metadata: {labels: {app: db}}
    spec:
      containers:
        - name: postgres
          image: postgres:15
          env:
            - {name: POSTGRES_USER, value: arcball}
            - {name: POSTGRES_DB, value: arcball}
            - name: POSTGRES_PASSWORD
              valueFrom: {secretKeyRef: {name: arcball, key: db-password}}
          ports: [{containerPort: 5432}]
          volumeMounts: [{name: data, mountPath: /var/lib/postgresql/data}]
  volumeClaimTemplates:
    - metadata: {name: data}
      spec: {accessModes: [ReadWriteOnce], resources: {requests: {storage: 10Gi}}}
---
apiVersion: v1
kind: Service
metadata: {name: db}
spec: {selector: {app: db}, ports: [{port: 5432}]}
---
apiVersion: apps/v1
kind: StatefulSet
metadata: {name: store}
spec:
  serviceName: store
  replicas: 1
  selector: {matchLabels: {app: store}}
  template:
    metadata: {labels: {app: store}}
    spec:
      initContainers:  # the bucket is a folder of the gateway's
        - {name: bucket, image: busybox, command: [mkdir, -p, /buckets/arcball],
           volumeMounts: [{name: buckets, mountPath: /buckets}]}
      containers:
        - name: versitygw
          image: versity/versitygw:v1.8.0
          args: ["--access", "$(S3_KEY)", "--secret", "$(S3_SECRET)", "--port", ":7070",
                 "posix", "--nometa", "/buckets"]
          env:
            - name: S3_KEY
              valueFrom: {secretKeyRef: {name: arcball, key: s3-key}}
            - name: S3_SECRET
              valueFrom: {secretKeyRef: {name: arcball, key: s3-secret}}
          ports: [{containerPort: 7070}]
          volumeMounts: [{name: buckets, mountPath: /buckets}]
  volumeClaimTemplates:
    - metadata: {name: buckets}
      spec: {accessModes: [ReadWriteOnce], resources: {requests: {storage: 100Gi}}}
---
apiVersion: v1
kind: Service
metadata: {name: store}
spec: {selector: {app: store}, ports: [{port: 7070}]}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: scheduler}
spec:
  replicas: 1
  selector: {matchLabels: {app: scheduler}}
  template:
    metadata: {labels: {app: scheduler}}
    spec:
      containers:
        - name: scheduler
          image: arcball-render:latest
          command: ["dask", "scheduler", "--port", "8786", "--no-dashboard",
                    "--dashboard-address", ":8787"]
          ports: [{containerPort: 8786}]
---
apiVersion: v1
kind: Service
metadata: {name: scheduler}
spec: {selector: {app: scheduler}, ports: [{port: 8786}]}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: api}
spec:
  replicas: 2
  selector: {matchLabels: {app: api}}
  template:
    metadata: {labels: {app: api}}
    spec:
      containers:
        - name: api
          image: arcball-render:latest
          command: ["arcball-render", "serve", "--host", "0.0.0.0", "--port", "8000",
                    "--data-dir", "/data",
                    "--database", "postgresql://arcball@db:5432/arcball",
                    "--store", "s3://arcball/bed", "--scheduler", "tcp://scheduler:8786",
                    "--node", "$(POD_NAME)", "--auth", "required"]
          env:
            - name: POD_NAME
              valueFrom: {fieldRef: {fieldPath: metadata.name}}
            - {name: AWS_ENDPOINT_URL, value: "http://store:7070"}
            - {name: AWS_DEFAULT_REGION, value: us-east-1}
            - name: AWS_ACCESS_KEY_ID
              valueFrom: {secretKeyRef: {name: arcball, key: s3-key}}
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom: {secretKeyRef: {name: arcball, key: s3-secret}}
            - name: PGPASSWORD
              valueFrom: {secretKeyRef: {name: arcball, key: db-password}}
          ports: [{containerPort: 8000}]
          readinessProbe: {httpGet: {path: /readyz, port: 8000}, periodSeconds: 5}
          livenessProbe: {httpGet: {path: /healthz, port: 8000}, periodSeconds: 10}
          volumeMounts: [{name: scratch, mountPath: /data}]
      volumes: [{name: scratch, emptyDir: {}}]
---
apiVersion: v1
kind: Service
metadata: {name: api}
spec: {selector: {app: api}, ports: [{port: 80, targetPort: 8000}]}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: worker}
spec:
  replicas: 2
  selector: {matchLabels: {app: worker}}
  template:
    metadata: {labels: {app: worker}}
    spec:
      containers:
        - name: worker
          image: arcball-render:latest
          command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1",
                    "--nworkers", "1", "--no-dashboard", "--dashboard-address", ":0",
                    "--local-directory", "/tmp/dask",
                    "--preload", "service.jobs.worker_setup"]
          env:
            - {name: AWS_ENDPOINT_URL, value: "http://store:7070"}
            - {name: AWS_DEFAULT_REGION, value: us-east-1}
            - name: AWS_ACCESS_KEY_ID
              valueFrom: {secretKeyRef: {name: arcball, key: s3-key}}
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom: {secretKeyRef: {name: arcball, key: s3-secret}}
          resources: {requests: {cpu: "1", memory: 2Gi}}
